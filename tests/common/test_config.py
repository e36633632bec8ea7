"""Config loading: defaults, YAML, --set overrides and environment, with errors that name the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from sage.common.config import ConfigError, ServiceSettings, dump_config, load_config


def test_layers_apply_in_order(tmp_path: Path) -> None:
    file = tmp_path / "c.yaml"
    file.write_text("robot_id: fromfile\nmetrics_port: 9000\nzenoh: {mode: client}\n")
    env = {"SAGE_SIM__METRICS_PORT": "9200", "SAGE_SIM__ZENOH__CONNECT": '["tcp/127.0.0.1:7447"]'}
    cfg = load_config(ServiceSettings, "sim", file, ["robot_id=fromset"], env)
    assert cfg.robot_id == "fromset"
    assert cfg.metrics_port == 9200
    assert cfg.zenoh.mode == "client" and cfg.zenoh.connect == ["tcp/127.0.0.1:7447"]
    assert "robot_id: fromset" in dump_config(cfg)


def test_errors_name_the_field() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(ServiceSettings, "sim", None, ["metrics_port=99999", "zenoh.mode=bogus"], {})
    text = str(info.value)
    assert "metrics_port" in text and "zenoh.mode" in text


def test_unknown_field_is_a_typo(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="metric_port"):
        load_config(ServiceSettings, "sim", None, ["metric_port=1"], {})


def test_missing_and_broken_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(ServiceSettings, "sim", tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(ServiceSettings, "sim", bad)
