"""The bridge benchmark runs end to end on small images (figures are not checked: speed is the bench's job)."""

from __future__ import annotations

import argparse

import pytest

from sage.bench import ros2_bridge


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_bench_converts_every_frame(encoding: str) -> None:
    parser = argparse.ArgumentParser()
    ros2_bridge.add_arguments(parser)
    args = ["--width", "32", "--height", "24", "--frames", "5", "--depth-encoding", encoding]
    result = ros2_bridge.run(parser.parse_args(args))
    assert result["per_frame"]["n"] == 5  # run() raises unless each frame came out
    assert result["image"] == f"32x24 rgb8 + {encoding}"
