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


def test_zenoh_file_is_overridden_only_where_fields_are_set(tmp_path: Path) -> None:
    from sage.common.config import ZenohConfig
    from sage.common.transport import zenoh_config

    file = tmp_path / "z.json5"
    file.write_text('{ mode: "client", transport: { shared_memory: { enabled: false } } }')
    conf = zenoh_config(ZenohConfig(config_file=str(file)))
    assert conf.get_json("mode") == '"client"'
    assert conf.get_json("transport/shared_memory/enabled") == "false"
    conf = zenoh_config(ZenohConfig(config_file=str(file), mode="peer"))
    assert conf.get_json("mode") == '"peer"'


def test_zenoh_password_comes_from_a_file(tmp_path: Path) -> None:
    from sage.common.config import ZenohConfig
    from sage.common.errors import SageError
    from sage.common.transport import zenoh_config

    with pytest.raises(SageError, match="password_file"):
        zenoh_config(ZenohConfig(user="memory"))
    secret = tmp_path / "password"
    secret.write_text("s3cret\n")
    conf = zenoh_config(ZenohConfig(user="memory", password_file=str(secret)))
    assert conf.get_json("transport/auth/usrpwd/user") == '"memory"'
    assert conf.get_json("transport/auth/usrpwd/password") == '"s3cret"'
