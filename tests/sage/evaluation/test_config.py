"""Experiment configs: the named files validate, sweeps expand, overrides are checked against the stack."""

from __future__ import annotations

from pathlib import Path

import pytest

from sage.common.config import ConfigError
from sage.evaluation.config import (
    SPLITS,
    ArmConfig,
    apply_overrides,
    expand_arms,
    load_eval_config,
    named_configs,
    stack_config,
)
from sage.evaluation.episode import EpisodeTask
from sage.evaluation.episodes import EpisodeSpec


def test_named_configs_validate() -> None:
    names = set(named_configs())
    assert {"smoke", "e1", "e2", "e3", "e4", "e5"} <= names
    for name in names:
        config = load_eval_config(name)
        assert config.name == name
        assert config.scene_seeds


def test_splits_do_not_overlap() -> None:
    assert not set(SPLITS["dev"]) & set(SPLITS["test"])
    assert load_eval_config("e2").split == "dev" and load_eval_config("e3").split == "dev"
    assert load_eval_config("e1").split == "test" and load_eval_config("e4").split == "test"


def test_sweeps_expand_to_named_arms() -> None:
    arms = expand_arms(load_eval_config("e3").arms)
    assert len(arms) == 10
    assert arms[0].name == "sage[beta=0.0,top_k=5]"
    assert arms[0].overrides == {"coordinator.fusion.beta": 0.0, "coordinator.behavior.top_k": 5}
    e2 = [a.overrides["coordinator.fusion.beta"] for a in expand_arms(load_eval_config("e2").arms)]
    assert e2 == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    variants = [a.name for a in expand_arms(load_eval_config("e4").arms)]
    assert variants == [
        "fusion[variant=detector]",
        "fusion[variant=detector+map]",
        "fusion[variant=detector+memory]",
        "fusion[variant=all]",
    ]


def test_e1_baselines_are_policy_configurations() -> None:
    config = load_eval_config("e1")
    arms = {a.name: a for a in config.arms}
    nearest = stack_config(config, arms["nearest_frontier"]).coordinator
    assert nearest.fusion.variant == "detector" and nearest.frontiers.ranking == "nearest"
    vlfm = stack_config(config, arms["vlfm"]).coordinator
    assert (vlfm.value_map.fusion, vlfm.frontiers.ranking, vlfm.frontiers.value_pooling) == (
        "vlfm",
        "value",
        "median",
    )
    assert (
        not vlfm.detection.verification
        and vlfm.detection.soft_threshold == vlfm.detection.hard_threshold == 0.8
    )
    assert not (vlfm.relevance.exploration.suppress or vlfm.relevance.detection.suppress)
    assert stack_config(config, arms["sage_no_memory"]).coordinator.value_map.fusion == "sage"
    assert arms["nearest_frontier"].memory == arms["vlfm"].memory == arms["sage_no_memory"].memory == "off"
    assert stack_config(config, arms["sage_beta0"]).coordinator.fusion.beta == 0.0
    assert arms["oracle"].policy == "oracle"
    assert stack_config(config, arms["sage"]).sim.raycast_threads == 1


def test_overrides_name_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no field 'betta'"):
        apply_overrides({"coordinator": {"fusion": {"beta": 0.6}}}, {"coordinator.fusion.betta": 0.1})
    with pytest.raises(ConfigError, match="'beta' is not a section"):
        apply_overrides({"coordinator": {"fusion": {"beta": 0.6}}}, {"coordinator.fusion.beta.x": 0.1})
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\narms:\n  - name: a\n    overrides: {coordinator.fusion.beta: 2.0}\n")
    with pytest.raises(ConfigError, match="beta"):
        load_eval_config(str(bad))
    with pytest.raises(ConfigError, match="not one of the named configs"):
        load_eval_config("no-such-config")
    with pytest.raises(ValueError, match="oracle"):
        ArmConfig(name="o", policy="oracle", overrides={"coordinator.fusion.beta": 0.0})
    unknown = tmp_path / "unknown_reference.yaml"
    unknown.write_text(
        "name: u\nreference_arm: s[beta=0.5]\narms:\n  - {name: s, sweep: {coordinator.fusion.beta: [0.0]}}\n"
    )
    with pytest.raises(ConfigError, match=r"reference_arm 's\[beta=0.5\]' is not one of the arms"):
        load_eval_config(str(unknown))


def test_command_line_overrides() -> None:
    config = load_eval_config("smoke", ["workers=1", "num_scenes=1", "time_limit_s=10"])
    assert (config.workers, config.scene_seeds, config.time_limit_s) == (1, (1000,), 10.0)
    with pytest.raises(ConfigError, match="key=value"):
        load_eval_config("smoke", ["workers"])


def test_episode_task_travels_as_json() -> None:
    config = load_eval_config("e4")
    arm = expand_arms(config.arms)[1]
    task = EpisodeTask(
        spec=EpisodeSpec(arm.name, 2000, 0, ("bed", "sofa")),
        arm=arm,
        stack=stack_config(config, arm),
        step_s=0.1,
        time_limit_s=60.0,
        skip=frozenset({0}),
    )
    again = EpisodeTask.from_json(task.to_json())
    assert again.spec == task.spec and again.arm == task.arm and again.skip == task.skip
    assert again.stack.coordinator.fusion.variant == "detector+map"
