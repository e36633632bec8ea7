"""Bags: written with rosbags' rosbag2 writer, read with the ``mcap`` reader; replay refuses what is not
ROS 2 and skips what does not decode (counted, never sent on)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import StoragePlugin, Writer

from sage.commands.record import parse_topics
from sage.common.config import ZenohConfig
from sage.common.ros2.keys import convention
from sage.common.ros2.node import Ros2Node
from sage.common.ros2.types import TYPESTORE, msg_class, serialize
from sage.common.transport import free_tcp_port, open_session
from sage.ros2.bags import mcap_files, read_bag, replay_bag
from sage.ros2.config import robot_topics


@pytest.fixture
def node() -> Iterator[Ros2Node]:
    session = open_session(ZenohConfig(listen=[f"tcp/127.0.0.1:{free_tcp_port()}"]))
    ros = Ros2Node(session, convention("rmw_zenoh"), "bag_test")
    yield ros
    ros.close()
    session.close()


def write_bag(folder: Path, payloads: list[bytes]) -> None:
    writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=TYPESTORE)
    for i, data in enumerate(payloads):
        writer.write(connection, 1_000_000_000 + i * 10_000_000, data)
    writer.close()


def test_replay_publishes_valid_messages_and_skips_undecodable_ones(tmp_path: Path, node: Ros2Node) -> None:
    good = serialize(msg_class("std_msgs/msg/String")(data="hello"), "std_msgs/msg/String")
    write_bag(tmp_path / "bag", [good, b"\x00\x01\x00\x00\xff", good])
    assert [m.topic for m in read_bag(tmp_path / "bag")] == ["/chatter"] * 3
    stats = replay_bag(tmp_path / "bag", node, rate=10.0)
    assert (stats.published["/chatter"], stats.skipped["/chatter"]) == (2, 1)
    with pytest.raises(ValueError, match="rate must be positive"):
        replay_bag(tmp_path / "bag", node, rate=0.0)


def test_a_bag_that_is_not_ros2_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "json.mcap"
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start()
        schema = writer.register_schema("Point", "jsonschema", json.dumps({"type": "object"}).encode())
        channel = writer.register_channel("/points", "json", schema)
        writer.add_message(channel, log_time=1, data=b"{}", publish_time=1)
        writer.finish()
    with pytest.raises(ValueError, match="not ROS 2 cdr/ros2msg"):
        list(read_bag(path))


def test_bag_paths_and_topic_lists() -> None:
    with pytest.raises(FileNotFoundError, match="neither an"):
        mcap_files(Path("/nonexistent/bag"))
    assert parse_topics(None) == robot_topics()
    assert parse_topics(["/scan=sensor_msgs/msg/LaserScan"]) == {"/scan": "sensor_msgs/msg/LaserScan"}
    with pytest.raises(ValueError, match="must look like"):
        parse_topics(["/scan"])
