"""RIHS01 type hashes (REP-2011) as ``rosidl_generator_type_description`` computes them.

rmw_zenoh puts the hash in every key, so a wrong hash means silence, not an error. rosbags'
``Typestore.hash_rihs01`` builds the right JSON for messages and is reused here, with two corrections:

- rosidl hashes the IDL it generates from ``.msg`` files, where ``char`` becomes ``uint8``; rosbags keeps
  ``char`` (type id 13), which changes the hash of every type that contains one, among them
  ``service_msgs/msg/ServiceEventInfo`` and so every service. The hashing view maps it to ``uint8``.
- services and actions are not messages in rosbags. rosidl describes a service ``S`` as a struct with
  fields ``request_message``, ``response_message`` and ``event_message`` (``S_Event``: ``info``,
  ``request[<=1]``, ``response[<=1]``), and an action ``A`` as one with ``goal``, ``result``,
  ``feedback``, ``send_goal_service``, ``get_result_service`` and ``feedback_message``; the hashing view
  adds those structs.

tests/common/ros2/test_type_hash.py checks the results against hashes published by ROS 2 itself.
"""

from __future__ import annotations

import threading
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from sage.common.ros2.types import TYPESTORE, UnknownRos2Type, is_action, is_message, is_service

_lock = threading.Lock()
_cache: dict[str, str] = {}
_view_size = -1
_view = Typestore()


def _idl_field(desc: Any) -> Any:
    """``desc`` with msg ``char`` written as the ``uint8`` rosidl's IDL has."""
    if desc[0] == Nodetype.BASE:
        return (Nodetype.BASE, ("uint8", desc[1][1])) if desc[1][0] == "char" else desc
    if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return (desc[0], (_idl_field(desc[1][0]), desc[1][1]))
    return desc


def _struct(*fields: tuple[str, str]) -> tuple[list[Any], list[Any]]:
    return ([], [(name, (Nodetype.NAME, typename)) for name, typename in fields])


def _service_struct(srvtype: str) -> tuple[list[Any], list[Any]]:
    return _struct(
        ("request_message", f"{srvtype}_Request"),
        ("response_message", f"{srvtype}_Response"),
        ("event_message", f"{srvtype}_Event"),
    )


def _refresh_view() -> None:
    """Rebuild the hashing view when the type store has grown (``register_interface``)."""
    global _view_size
    if _view_size == len(TYPESTORE.fielddefs):
        return
    defs: dict[str, Any] = {}
    for name, (consts, fields) in TYPESTORE.fielddefs.items():
        defs[name] = (consts, [(fname, _idl_field(desc)) for fname, desc in fields])
    for name in list(defs):
        if name.endswith("_Request") and is_service(name[: -len("_Request")]):
            srvtype = name[: -len("_Request")]
            defs[srvtype] = _service_struct(srvtype)
        if name.endswith("_FeedbackMessage") and is_action(name[: -len("_FeedbackMessage")]):
            action = name[: -len("_FeedbackMessage")]
            defs[action] = _struct(
                ("goal", f"{action}_Goal"),
                ("result", f"{action}_Result"),
                ("feedback", f"{action}_Feedback"),
                ("send_goal_service", f"{action}_SendGoal"),
                ("get_result_service", f"{action}_GetResult"),
                ("feedback_message", f"{action}_FeedbackMessage"),
            )
    _view.fielddefs = defs
    _view_size = len(TYPESTORE.fielddefs)
    _cache.clear()


def rihs01(typename: str) -> str:
    """``RIHS01_<64 hex>`` of a message, service (also an action's ``X_SendGoal``) or action type."""
    with _lock:
        _refresh_view()
        if typename not in _cache:
            if not (is_message(typename) or is_service(typename) or is_action(typename)):
                raise UnknownRos2Type(f"unknown ROS 2 type {typename!r}")
            _cache[typename] = _view.hash_rihs01(typename)
        return _cache[typename]
