"""The bridge's config: REP-105 and camera-driver defaults, and names that ROS would refuse are refused."""

from __future__ import annotations

import pytest

from sage.common.config import ConfigError, load_config
from sage.services.ros2_bridge.config import Ros2BridgeConfig


def test_defaults_are_rep_105_frames_realsense_topics_and_nav2_actions() -> None:
    config = Ros2BridgeConfig(instance="test")
    assert (config.frames.map, config.frames.base, config.frames.camera) == (
        "map",
        "base_link",
        "camera_color_optical_frame",
    )
    assert config.topics.depth == "/camera/aligned_depth_to_color/image_raw"
    assert (config.actions.navigate_to_pose, config.actions.spin) == ("navigate_to_pose", "spin")
    assert (config.ros.convention, config.ros.domain_id) == ("rmw_zenoh", 0)


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("topics.color=/camera//image", "topics.color"),
        ("topics.map=/map/", "topics.map"),
        ("frames.camera=camera optical", "frames.camera"),
        ("ros.domain_id=300", "ros.domain_id"),
        ("ros.convention=dds", "ros.convention"),
    ],
)
def test_a_bad_name_or_setting_is_refused_naming_its_field(override: str, field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_config(Ros2BridgeConfig, "ros2-bridge", overrides=[override], environ={})
