"""ROS 2 bags of a robot's streams: record them from Zenoh, publish them back onto Zenoh.

A recording is a rosbag2 folder (``metadata.yaml`` and one ``.mcap`` file, ROS 2 message encoding
``cdr``, each schema the ``ros2msg`` definition of its type with its dependencies, as ``ros2 bag record
-s mcap`` writes it), written with rosbags' rosbag2 writer, so ``ros2 bag play``, Foxglove and the
``mcap`` tools open it. Messages are logged at their receive time (wall clock, ns), as rosbag2 does.

Replay reads any MCAP file with ROS 2 schemas (ours, or one recorded on a robot) with the ``mcap``
reader and publishes each message on its topic through a :class:`~sage.common.ros2.node.Ros2Node`, at
the pace of the log times (``rate`` times faster), so the bridge, the memory and the detector build
the memory from the recording as they would from the robot.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer

from sage.common.ros2.node import Ros2Node, Ros2Publisher
from sage.common.ros2.types import TYPESTORE, Ros2DecodeError, deserialize, is_message, serialize

log = logging.getLogger(__name__)


@dataclass
class RecordStats:
    """Messages written and payloads refused, per topic."""

    written: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)


class BagRecorder:
    """Subscribes to ``topics`` (name to ROS 2 type) and writes every valid message to a rosbag2 folder.

    A topic gets its connection (and schema) when its first message arrives, so a topic nothing
    publishes leaves no empty channel behind.
    """

    def __init__(self, folder: Path, node: Ros2Node, topics: dict[str, str]) -> None:
        if folder.exists():
            raise FileExistsError(f"{folder} exists; rosbag2 writes a new folder: pick another name")
        for topic, typename in topics.items():
            if not is_message(typename):
                raise ValueError(
                    f"topic {topic}: {typename!r} is not a message type of the project type store"
                )
        self.folder = folder
        self.stats = RecordStats()
        self._lock = threading.Lock()
        self._writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self._closed = False
        for topic, typename in topics.items():
            node.subscribe(topic, typename, self._writes(topic, typename), on_error=self._rejects(topic))

    def _writes(self, topic: str, typename: str) -> Callable[[object], None]:
        def write(msg: object) -> None:
            data = serialize(msg, typename)
            stamp_ns = time.time_ns()
            with self._lock:
                if self._closed:
                    return
                connection = self._connections.get(topic)
                if connection is None:
                    connection = self._writer.add_connection(topic, typename, typestore=TYPESTORE)
                    self._connections[topic] = connection
                self._writer.write(connection, stamp_ns, data)  # type: ignore[arg-type]
                self.stats.written[topic] += 1

        return write

    def _rejects(self, topic: str) -> Callable[[str], None]:
        def reject(reason: str) -> None:
            with self._lock:
                self.stats.rejected[topic] += 1

        return reject

    def close(self) -> None:
        """Finish the bag (MCAP summary, metadata.yaml); later messages are dropped."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._writer.close()


def mcap_files(path: Path) -> list[Path]:
    """The MCAP file, or the ``.mcap`` files of a rosbag2 folder in order; FileNotFoundError if none."""
    if path.is_file():
        return [path]
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    if not files:
        raise FileNotFoundError(f"{path} is neither an .mcap file nor a rosbag2 folder with one")
    return files


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: its topic, type, log time (ns) and CDR payload."""

    topic: str
    typename: str
    log_time_ns: int
    data: bytes


def read_bag(path: Path, topics: set[str] | None = None) -> Iterator[BagMessage]:
    """The messages of a bag in log-time order, ROS 2 (``cdr`` with ``ros2msg`` schemas) only."""
    for file in mcap_files(path):
        with file.open("rb") as stream:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages(
                topics=sorted(topics) if topics else None, log_time_order=True
            ):
                if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                    raise ValueError(
                        f"{file}: channel {channel.topic} is {channel.message_encoding} with "
                        f"{schema.encoding if schema else 'no'} schema, not ROS 2 cdr/ros2msg"
                    )
                yield BagMessage(channel.topic, schema.name, message.log_time, bytes(message.data))


@dataclass
class ReplayStats:
    """Messages published, and those skipped (type unknown to the store, or undecodable), per topic."""

    published: Counter[str] = field(default_factory=Counter)
    skipped: Counter[str] = field(default_factory=Counter)
    duration_s: float = 0.0


def replay_bag(
    path: Path,
    node: Ros2Node,
    rate: float = 1.0,
    loop: bool = False,
    topics: set[str] | None = None,
    stop: threading.Event | None = None,
) -> ReplayStats:
    """Publish a bag's messages on their topics, spaced by their log times divided by ``rate``.

    Every payload is decoded before it goes out (a bad one is skipped and counted, never sent on);
    ``loop`` starts over at the end until ``stop`` is set.
    """
    if not rate > 0.0:
        raise ValueError(f"rate must be positive, got {rate}")
    stop = stop or threading.Event()
    stats = ReplayStats()
    publishers: dict[tuple[str, str], Ros2Publisher] = {}
    started = time.monotonic()
    while not stop.is_set():
        first_ns: int | None = None
        pass_start = time.monotonic()
        for item in read_bag(path, topics):
            first_ns = item.log_time_ns if first_ns is None else first_ns
            due = pass_start + (item.log_time_ns - first_ns) * 1e-9 / rate
            if stop.wait(max(0.0, due - time.monotonic())):
                break
            if not is_message(item.typename):
                stats.skipped[item.topic] += 1
                continue
            try:
                msg = deserialize(item.data, item.typename)
            except Ros2DecodeError as exc:
                log.warning("skipping a message on %s: %s", item.topic, exc)
                stats.skipped[item.topic] += 1
                continue
            key = (item.topic, item.typename)
            if key not in publishers:
                publishers[key] = node.publisher(item.topic, item.typename)
            publishers[key].publish(msg)
            stats.published[item.topic] += 1
        if not loop or first_ns is None:
            break
    stats.duration_s = time.monotonic() - started
    return stats
