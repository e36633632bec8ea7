"""Where ROS 2 traffic lives on Zenoh: the key conventions of ``rmw_zenoh`` and ``zenoh-bridge-ros2dds``.

``rmw_zenoh`` (rmw_zenoh_cpp, Jazzy and later; ros2/rmw_zenoh docs/design.md and
src/detail/liveliness_utils.cpp):

- data key ``<domain_id>/<fully qualified name without leading slash>/<DDS type name>/<RIHS01 hash>``,
  e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``; a service's key has the service type
  (``example_interfaces::srv::dds_::AddTwoInts_``), an action's parts are the services
  ``<action>/_action/{send_goal,cancel_goal,get_result}`` and topics ``<action>/_action/{feedback,status}``;
- every entity announces itself with a liveliness token (:func:`liveliness_token`) and every sample,
  query and reply carries a 33-byte attachment (:class:`Attachment`).

``zenoh-bridge-ros2dds`` (eclipse-zenoh/zenoh-plugin-ros2dds, ros2_utils.rs ``ros2_name_to_key_expr``): the
key is the ROS name without its leading slash, prefixed by the bridge's ``namespace`` if it has one (the
bridge prefixes every name, absolute ones included); services and actions are queryables on the same kind
of key, the action parts under ``<action>/_action/...``; no type in the key, no attachment needed.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from typing import Literal

from sage.common.ros2.type_hash import rihs01

ConventionName = Literal["rmw_zenoh", "ros2dds"]
ActionServicePart = Literal["send_goal", "cancel_goal", "get_result"]
ActionTopicPart = Literal["feedback", "status"]
EntityKind = Literal["NN", "MP", "MS", "SS", "SC"]

_NAME = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def _check_name(name: str, what: str) -> None:
    if not _NAME.match(name):
        raise ValueError(
            f"{what} {name!r} is not a ROS name (letters, digits and '_' in '/'-separated tokens, "
            "no wildcards, no trailing '/')"
        )


def normalize_namespace(namespace: str) -> str:
    """``""``, ``"/"`` and ``"robot1/"`` become ``"/"``, ``"/"`` and ``"/robot1"``."""
    namespace = "/" + namespace.strip("/")
    if namespace != "/":
        _check_name(namespace, "namespace")
    return namespace


def resolve_name(name: str, namespace: str = "/") -> str:
    """The fully qualified ROS name: absolute names stay, relative ones go under ``namespace``."""
    _check_name(name, "name")
    if name.startswith("/"):
        return name
    namespace = normalize_namespace(namespace)
    return f"{namespace.rstrip('/')}/{name}"


def dds_type_name(typename: str) -> str:
    """``sensor_msgs/msg/Image`` -> ``sensor_msgs::msg::dds_::Image_`` (the name rmw puts in keys)."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name as liveliness tokens carry it: every ``/`` replaced by ``%``."""
    return name.replace("/", "%")


def action_part_type(action_type: str, part: str) -> str:
    """The type rmw uses for one part of an action (``nav2_msgs/action/Spin`` + ``send_goal`` ...)."""
    types = {
        "send_goal": f"{action_type}_SendGoal",
        "get_result": f"{action_type}_GetResult",
        "cancel_goal": "action_msgs/srv/CancelGoal",
        "feedback": f"{action_type}_FeedbackMessage",
        "status": "action_msgs/msg/GoalStatusArray",
    }
    if part not in types:
        raise ValueError(f"unknown action part {part!r}; expected one of {sorted(types)}")
    return types[part]


# -- QoS, liveliness and attachments (rmw_zenoh) ----------------------------------------------------------
RMW_ZENOH_DEFAULT_DEPTH = 42
"""rmw_zenoh's default history depth (qos.cpp); a depth equal to it is left out of the QoS string."""


@dataclass(frozen=True)
class Qos:
    """The QoS settings a ROS 2 endpoint declares; defaults are rmw_zenoh's (reliable, volatile, keep last)."""

    depth: int = 10
    transient_local: bool = False
    best_effort: bool = False

    def keyexpr(self) -> str:
        """rmw_zenoh's compact form (``qos_to_keyexpr``): values equal to its defaults are left blank.

        ``reliability:durability:history,depth:deadline_s,ns:lifespan_s,ns:liveliness,lease_s,ns``, with
        rmw's enum values (BEST_EFFORT 2, TRANSIENT_LOCAL 1); deadline, lifespan and lease are infinite.
        """
        reliability = "2" if self.best_effort else ""
        durability = "1" if self.transient_local else ""
        depth = "" if self.depth == RMW_ZENOH_DEFAULT_DEPTH else str(self.depth)
        return f"{reliability}:{durability}:,{depth}:,:,:,,"


SERVICE_QOS = Qos(depth=10)
"""rmw_qos_profile_services_default."""
ACTION_STATUS_QOS = Qos(depth=1, transient_local=True)
"""rcl_action_qos_profile_status_default: late joiners get the current goal states."""


def liveliness_token(
    *,
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: EntityKind,
    node_namespace: str,
    node_name: str,
    enclave: str = "/",
    name: str | None = None,
    typename: str | None = None,
    qos: Qos | None = None,
) -> str:
    """rmw_zenoh's liveliness key of a node (``NN``) or of one of its endpoints.

    ``@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<namespace>/<node>`` and, for endpoints,
    ``/<qualified name>/<DDS type>/<hash>/<qos>``, names mangled with ``%`` (liveliness_utils.cpp).
    """
    parts = [
        "@ros2_lv",
        str(domain_id),
        zid,
        str(node_id),
        str(node_id if kind == "NN" else entity_id),
        kind,
        mangle(enclave),
        mangle(normalize_namespace(node_namespace)),
        mangle(node_name),
    ]
    if kind != "NN":
        if name is None or typename is None or qos is None:
            raise ValueError("an endpoint's liveliness token needs its name, type and QoS")
        parts += [mangle(name), dds_type_name(typename), rihs01(typename), qos.keyexpr()]
    return "/".join(parts)


GID_SIZE = 16
_ATTACHMENT = struct.Struct("<qqB16s")


@dataclass(frozen=True)
class Attachment:
    """What rmw_zenoh attaches to every sample, query and reply (attachment_helpers.cpp, design.md).

    Little-endian int64 sequence number, int64 source timestamp (ns since the UNIX epoch), then the
    16-byte GID with its length as one leading byte: 33 bytes in all. A service reply echoes the
    request's sequence number and GID, which is how rmw_zenoh's client matches it to its request.
    """

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_SIZE:
            raise ValueError(f"a GID has {GID_SIZE} bytes, got {len(self.gid)}")
        return _ATTACHMENT.pack(self.sequence_number, self.source_timestamp_ns, GID_SIZE, self.gid)

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """The attachment in ``data``; ValueError (one line) unless it is exactly rmw_zenoh's layout."""
        if len(data) != _ATTACHMENT.size:
            raise ValueError(f"rmw_zenoh attachment has {_ATTACHMENT.size} bytes, got {len(data)}")
        sequence_number, timestamp, gid_size, gid = _ATTACHMENT.unpack(data)
        if gid_size != GID_SIZE:
            raise ValueError(f"rmw_zenoh attachment GID length byte is {gid_size}, expected {GID_SIZE}")
        return cls(sequence_number, timestamp, gid)


# -- conventions --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KeyConvention:
    """Keys of topics, services and actions for one convention, domain id and namespace."""

    name: ConventionName
    domain_id: int = 0
    namespace: str = "/"

    @property
    def announces(self) -> bool:
        """Whether endpoints must declare liveliness tokens and attach :class:`Attachment` (rmw_zenoh)."""
        return self.name == "rmw_zenoh"

    def qualified(self, name: str) -> str:
        """The fully qualified ROS name ``name`` has under this convention's namespace."""
        if self.name == "rmw_zenoh":
            return resolve_name(name, self.namespace)
        _check_name(name, "name")  # the bridge prefixes every name with its namespace
        absolute = name if name.startswith("/") else "/" + name
        return absolute if self.namespace == "/" else self.namespace + absolute

    def _key(self, name: str, typename: str) -> str:
        path = self.qualified(name).lstrip("/")
        if self.name == "ros2dds":
            return path
        return f"{self.domain_id}/{path}/{dds_type_name(typename)}/{rihs01(typename)}"

    def topic_key(self, topic: str, typename: str) -> str:
        """The key to publish ``topic`` on."""
        return self._key(topic, typename)

    def topic_selector(self, topic: str, typename: str) -> str:
        """The key expression to subscribe to ``topic`` with; rmw_zenoh: the type's name, any hash."""
        if self.name == "ros2dds":
            return self._key(topic, typename)
        path = self.qualified(topic).lstrip("/")
        return f"{self.domain_id}/{path}/{dds_type_name(typename)}/*"

    def service_key(self, service: str, srvtype: str) -> str:
        """The queryable / get key of ``service``."""
        return self._key(service, srvtype)

    def action_service_key(self, action: str, action_type: str, part: ActionServicePart) -> str:
        return self._key(f"{action}/_action/{part}", action_part_type(action_type, part))

    def action_topic_key(self, action: str, action_type: str, part: ActionTopicPart) -> str:
        return self._key(f"{action}/_action/{part}", action_part_type(action_type, part))


def convention(name: ConventionName, domain_id: int = 0, namespace: str = "") -> KeyConvention:
    """The :class:`KeyConvention` ``name`` (``"rmw_zenoh"`` or ``"ros2dds"``) for a domain and namespace."""
    if name not in ("rmw_zenoh", "ros2dds"):
        raise ValueError(f"unknown ROS 2 key convention {name!r}; expected 'rmw_zenoh' or 'ros2dds'")
    if not 0 <= domain_id <= 232:
        raise ValueError(f"ROS_DOMAIN_ID must be within 0..232, got {domain_id}")
    return KeyConvention(name, domain_id, normalize_namespace(namespace))
