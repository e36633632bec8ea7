"""``sage sim generate`` and ``sage sim show`` through their argparse commands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from PIL import Image

from sage.common.scene import SCENE_FILE, load_scene
from sage.scenes.cli import add_commands


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="sage sim")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_generate_then_show_with_a_trajectory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene_dir = tmp_path / "home"
    assert (
        _run(["generate", "--seed", "3", "--out", str(scene_dir), "--picture", str(tmp_path / "gen.png")])
        == 0
    )
    assert "rooms" in capsys.readouterr().out
    scene = load_scene(scene_dir)
    assert scene.seed == 3 and (tmp_path / "gen.png").stat().st_size > 0
    trajectory = tmp_path / "path.json"
    trajectory.write_text(json.dumps([[1.0, 1.0], [2.0, 1.5, 0.3], [3.0, 2.0]]))
    picture = tmp_path / "out" / "top.png"
    assert _run(["show", str(scene_dir), "--out", str(picture), "--trajectory", str(trajectory)]) == 0
    with Image.open(picture) as image:
        assert image.size[0] > 300 and image.size[1] > 200


def test_broken_inputs_exit_with_code_2_and_say_why(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    (tmp_path / SCENE_FILE).write_text('{"rooms": []}')
    assert _run(["show", str(tmp_path), "--out", str(tmp_path / "x.png")]) == 2
    assert "rooms: List should have at least 1 item" in caplog.text
    assert _run(["generate", "--seed", "1", "--rooms", "12", "--out", str(tmp_path / "g")]) == 2
    assert "num_rooms must lie in" in caplog.text
    _run(["generate", "--seed", "1", "--out", str(tmp_path / "ok")])
    bad = tmp_path / "bad.json"
    bad.write_text('{"x": 1}')
    assert (
        _run(["show", str(tmp_path / "ok"), "--out", str(tmp_path / "y.png"), "--trajectory", str(bad)]) == 2
    )
    assert "list of [x, y] points" in caplog.text


@pytest.mark.slow
def test_bench_reports_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(["bench", "--json", "--frames", "2", "--seeds", "1", "--sim-seconds", "1"]) == 0
    results = json.loads(capsys.readouterr().out)
    for renderer in ("raycast", "raster"):  # side by side in one run
        assert (
            results["render_320x240"][renderer]["fps"] > 0 and results["render_640x480"][renderer]["fps"] > 0
        )
        assert results["loop_10hz"][renderer]["sim_s"] >= 1.0
    assert results["render_320x240"]["raster_speedup"] > 0 and results["loop_10hz"]["raster_speedup"] > 0
    assert results["generate"]["scenes"] == 1
    assert set(results["targets_met"]) == {
        "raycast:render_320x240_fps>=300",
        "raster:render_320x240_fps>=300",
        "raycast:loop_real_time_factor>=25",
        "raster:loop_real_time_factor>=25",
        "generate_max_s<2",
    }
