"""Camera HFOV and base radius, configured in sim and coordinator alike, must agree wherever a stack is known."""

from __future__ import annotations

import re
from operator import attrgetter
from pathlib import Path

import pydantic
import pytest

from sage.common.config import ConfigError
from sage.launcher import check_stack_configs, start_stack
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.sim.config import SimConfig
from sage.shared_quantities import SHARED_QUANTITIES, check_shared_quantities
from sage.stack import StackConfig


def test_the_defaults_agree() -> None:
    check_shared_quantities(SimConfig(), CoordinatorConfig())
    StackConfig()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"sim": {"camera": {"hfov_deg": 90.0}}},
            "sim.camera.hfov_deg is 90.0 but coordinator.camera.hfov_deg is 79.0",
        ),
        (
            {"coordinator": {"robot_radius_m": 0.25}},
            "sim.base.radius_m is 0.18 but coordinator.robot_radius_m is 0.25",
        ),
    ],
)
def test_a_stack_config_that_disagrees_names_both_fields_and_values(data: dict, message: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=re.escape(message)):
        StackConfig.model_validate(data)


def test_changing_both_sides_together_is_fine() -> None:
    stack = StackConfig.model_validate(
        {"sim": {"camera": {"hfov_deg": 90.0}}, "coordinator": {"camera": {"hfov_deg": 90.0}}}
    )
    assert stack.coordinator.camera.hfov_deg == stack.sim.camera.hfov_deg == 90.0


def test_every_shared_field_exists_on_both_sides() -> None:
    sim, coordinator = SimConfig(), CoordinatorConfig()
    for quantity in SHARED_QUANTITIES:
        assert isinstance(attrgetter(quantity.sim_field)(sim), float), quantity
        assert isinstance(attrgetter(quantity.coordinator_field)(coordinator), float), quantity


def test_the_launcher_reads_what_the_processes_will_load(tmp_path: Path) -> None:
    sim_file = tmp_path / "sim.yaml"
    sim_file.write_text("sim:\n  camera:\n    hfov_deg: 90.0\n")
    files = {"sim": sim_file, "coordinator": None}
    with pytest.raises(
        ConfigError, match=re.escape("sim.camera.hfov_deg is 90.0 but coordinator.camera.hfov_deg is 79.0")
    ):
        check_stack_configs(files, {"sim": {}, "coordinator": {}})
    check_stack_configs(
        files, {"sim": {}, "coordinator": {"SAGE_COORDINATOR__COORDINATOR__CAMERA__HFOV_DEG": "90"}}
    )


def test_sage_up_refuses_a_disagreeing_stack_before_starting_anything(tmp_path: Path) -> None:
    (tmp_path / "coordinator.yaml").write_text("coordinator:\n  robot_radius_m: 0.3\n")
    log_dir = tmp_path / "logs"
    with pytest.raises(ConfigError, match=re.escape("coordinator.robot_radius_m is 0.3")):
        start_stack(["sim", "coordinator"], config_dir=tmp_path, log_dir=log_dir)
    assert not log_dir.exists()
