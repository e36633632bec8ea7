"""Evaluation configs: which scenes, start poses and queries, which methods ("arms"), which limits.

An experiment (E1 to E5 of the thesis, chapter 5) is one YAML file under ``evaluation/configs/``. It names a
split of scene seeds, how many start poses per scene, how many queries per episode, the time limit, and
a list of arms. An arm is a policy (``sage`` or the ground-truth ``oracle``), a memory mode, and
overrides of the :class:`~sage.stack.StackConfig` as dotted paths (``coordinator.fusion.beta: 0.0``);
an arm with a ``sweep`` expands into one arm per combination of the swept values (E2, E3).

Splits (DESIGN.md section 7; docs/evaluation.md): ``dev`` (scene seeds 1000 to 1019) is for tuning,
``test`` (2000 to 2049) for reporting; nothing is tuned on ``test``.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import Field, ValidationError, field_validator, model_validator

from sage.common.config import ConfigError, StrictModel, describe_errors, read_yaml_mapping
from sage.runner import STEP_S
from sage.services.sim.config import MAX_FLEET_ROBOTS
from sage.services.sim.config import FleetConfig as SimFleetConfig
from sage.services.sim.home_changes import HomeChangeConfig
from sage.stack import StackConfig

SPLITS: dict[str, tuple[int, ...]] = {
    "dev": tuple(range(1000, 1020)),
    "test": tuple(range(2000, 2050)),
}
"""Scene seeds of each split: ``generate_scene(seed)`` builds the home."""

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
"""Where named configs live (``sage eval --config NAME`` reads ``CONFIG_DIR / NAME.yaml``): package data,
so that an installed wheel or image has them."""

Policy = Literal["sage", "oracle"]
MemoryMode = Literal["persistent", "off"]


def _check_dotted(value: dict[str, Any]) -> dict[str, Any]:
    for key in value:
        if not key or any(not part for part in key.split(".")):
            raise ValueError(f"override key {key!r} must be a dotted path such as coordinator.fusion.beta")
    return value


class ArmConfig(StrictModel):
    """One method under test: a policy, a memory mode and stack overrides (optionally swept)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.+=,\[\]-]{1,120}$", description="label in results and reports")
    description: str = Field(default="", description="what this arm stands for, for the report")
    policy: Policy = Field(
        default="sage", description="sage: the full stack in the synchronous runner; oracle: ground truth"
    )
    memory: MemoryMode = Field(
        default="persistent",
        description="persistent: memory kept across the queries of an episode; off: the coordinator "
        "treats the memory as absent (no queries, no memory nodes, no s_mem term)",
    )
    robots: int = Field(
        default=1,
        ge=1,
        le=MAX_FLEET_ROBOTS,
        description="robots searching each query together in one home with one shared memory "
        "(robot0, robot1, ...; sage.fleet_runner); 1: the single-robot runner",
    )
    overrides: dict[str, Any] = Field(
        default_factory=dict, description="dotted StackConfig paths and their values"
    )
    sweep: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="dotted paths and value lists; the arm expands into their cartesian product",
    )

    @field_validator("overrides", "sweep")
    @classmethod
    def _dotted(cls, value: dict[str, Any]) -> dict[str, Any]:
        return _check_dotted(value)

    @field_validator("sweep")
    @classmethod
    def _non_empty(cls, value: dict[str, list[Any]]) -> dict[str, list[Any]]:
        empty = [k for k, v in value.items() if not v]
        if empty:
            raise ValueError(f"sweep values must not be empty for {empty}")
        return value

    @model_validator(mode="after")
    def _oracle_is_plain(self) -> ArmConfig:
        if self.policy == "oracle" and (self.overrides or self.sweep or self.memory != "persistent"):
            raise ValueError(f"arm {self.name!r}: the oracle uses no perception, so it takes no overrides")
        if self.policy == "oracle" and self.robots != 1:
            raise ValueError(f"arm {self.name!r}: the oracle drives one robot, got robots: {self.robots}")
        return self

    def robot_ids(self) -> list[str]:
        """The fleet's robot ids, ``robot0`` first (the one a single-robot arm drives)."""
        return [f"robot{i}" for i in range(self.robots)]


class EvalConfig(StrictModel):
    """A named experiment: episode set, limits, workers and arms."""

    name: str = Field(pattern=r"^[A-Za-z0-9_-]{1,64}$", description="the experiment's name")
    description: str = Field(default="", description="what the experiment answers")
    split: Literal["dev", "test"] = Field(default="test", description="scene seeds to draw from (SPLITS)")
    num_scenes: int | None = Field(
        default=None, ge=1, description="use the first N scenes of the split; null: all of them"
    )
    starts_per_scene: int = Field(
        default=2, ge=1, le=100, description="start poses per scene (sim seeds 0 .. N-1)"
    )
    queries_per_episode: int = Field(default=5, ge=1, le=20, description="targets searched one after another")
    query_seed: int = Field(default=42, ge=0, description="seed of the target sampling (thesis: 42)")
    time_limit_s: float = Field(default=300.0, gt=0.0, description="sim-time limit of each query")
    workers: int = Field(default=2, ge=1, le=64, description="parallel worker processes")
    step_s: float = Field(
        default=STEP_S,
        gt=0.0,
        le=1.0,
        description="sim time per runner step; every stage's rate comes from the stack's service configs",
    )
    stack: dict[str, Any] = Field(
        default_factory=dict, description="dotted StackConfig overrides applied to every arm"
    )
    arms: list[ArmConfig] = Field(min_length=1)
    reference_arm: str | None = Field(
        default=None,
        description="the arm every other is paired with in the report (a sweep's default value); "
        "null: sage when the run has it, else the first arm",
    )
    example_trajectories: int = Field(
        default=3, ge=0, le=50, description="top-down trajectory pictures in the report"
    )
    targets: list[str] = Field(
        default_factory=list,
        max_length=200,
        description="open-vocabulary target phrases searched instead of category names: each episode "
        "draws its queries from the phrases naming a category its scene holds (sage.evaluation.targets)",
    )
    target_categories: dict[str, list[str]] = Field(
        default_factory=dict,
        description="explicit phrase -> categories mappings; other phrases are mapped by text embedding",
    )
    home_changes: HomeChangeConfig = Field(
        default_factory=HomeChangeConfig,
        description="objects moved, removed or added before each query after the first (a changing home; "
        "sage.services.sim.home_changes); the default is a static home",
    )
    fleet: SimFleetConfig = Field(
        default_factory=SimFleetConfig,
        description="where the robots of an arm with robots > 1 start and how they see each other "
        "(the simulator's fleet settings; robot0 starts at the episode's start pose, the others seeded "
        "from it); its robots and start_poses stay empty: each arm's robots count names them",
    )

    @field_validator("stack")
    @classmethod
    def _dotted(cls, value: dict[str, Any]) -> dict[str, Any]:
        return _check_dotted(value)

    @model_validator(mode="after")
    def _valid_arms(self) -> EvalConfig:
        names = [a.name for a in expand_arms(self.arms)]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"arm names must be unique after expanding sweeps, repeated: {duplicates}")
        if self.reference_arm is not None and self.reference_arm not in names:
            raise ValueError(f"reference_arm {self.reference_arm!r} is not one of the arms {names}")
        if self.num_scenes is not None and self.num_scenes > len(SPLITS[self.split]):
            raise ValueError(
                f"num_scenes {self.num_scenes} exceeds the {len(SPLITS[self.split])} scenes of split {self.split!r}"
            )
        if self.fleet.robots or self.fleet.start_poses:
            raise ValueError(
                "fleet.robots and fleet.start_poses must stay empty: an arm's robots count names its robots, "
                "and each episode's start pose places robot0"
            )
        for arm in expand_arms(self.arms):
            stack_config(self, arm)
            if arm.robots > 1 and self.home_changes.enabled:
                raise ValueError(
                    f"arm {arm.name!r}: home changes are not run with a fleet yet; give it robots: 1 "
                    "or disable home_changes"
                )
        return self

    def fleet_of(self, arm: ArmConfig) -> SimFleetConfig:
        """The simulator's fleet settings for ``arm``'s robots."""
        return self.fleet.model_copy(update={"robots": arm.robot_ids()})

    @property
    def scene_seeds(self) -> tuple[int, ...]:
        seeds = SPLITS[self.split]
        return seeds if self.num_scenes is None else seeds[: self.num_scenes]


def expand_arms(arms: list[ArmConfig]) -> list[ArmConfig]:
    """Arms with their sweeps expanded: one arm per combination, named ``name[key=value,...]``.

    Only the last part of each dotted key goes into the name (``beta=0.2``), so names stay readable.
    """
    out: list[ArmConfig] = []
    for arm in arms:
        if not arm.sweep:
            out.append(arm)
            continue
        keys = list(arm.sweep)
        for combo in itertools.product(*(arm.sweep[k] for k in keys)):
            label = ",".join(f"{k.rsplit('.', 1)[-1]}={_label(v)}" for k, v in zip(keys, combo, strict=True))
            out.append(
                arm.model_copy(
                    update={
                        "name": f"{arm.name}[{label}]",
                        "overrides": {**arm.overrides, **dict(zip(keys, combo, strict=True))},
                        "sweep": {},
                    }
                )
            )
    return out


def _label(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def apply_overrides(tree: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of a nested mapping with dotted-path overrides set (``a.b.c: 1`` sets tree[a][b][c])."""
    out = json.loads(json.dumps(tree))
    for key, value in overrides.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if not isinstance(child, dict):
                raise ConfigError(f"override {key!r}: {part!r} is not a section of the stack config")
            node = child
        if parts[-1] not in node:
            raise ConfigError(f"override {key!r}: the stack config has no field {parts[-1]!r} there")
        node[parts[-1]] = value
    return out


def stack_config(config: EvalConfig, arm: ArmConfig) -> StackConfig:
    """The effective stack of an arm: defaults, then the experiment's overrides, then the arm's."""
    base = StackConfig().model_dump(mode="json")
    tree = apply_overrides(apply_overrides(base, config.stack), arm.overrides)
    try:
        return StackConfig.model_validate(tree)
    except ValidationError as exc:
        lines = [f"  {'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors(include_url=False)]
        raise ConfigError(f"arm {arm.name!r} gives an invalid stack config:\n" + "\n".join(lines)) from exc


def named_configs(directory: Path = CONFIG_DIR) -> dict[str, Path]:
    """Named configs (file stem -> path) in ``directory``."""
    return {p.stem: p for p in sorted(directory.glob("*.yaml"))} if directory.is_dir() else {}


def load_eval_config(name_or_path: str, overrides: list[str] | None = None) -> EvalConfig:
    """A config by name (``evaluation/configs/NAME.yaml``) or by path, with ``key=value`` overrides.

    Overrides address the experiment's own fields (``workers=1``, ``num_scenes=3``), parsed as YAML.
    """
    path = Path(name_or_path)
    if not path.is_file():
        named = named_configs()
        if name_or_path not in named:
            raise ConfigError(
                f"no eval config {name_or_path!r}: not a file, and not one of the named configs "
                f"({', '.join(named) or f'none in {CONFIG_DIR}'})"
            )
        path = named[name_or_path]
    data = read_yaml_mapping(path, f"eval config {path}")
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r} must look like key=value")
        data[key] = yaml.safe_load(value)
    try:
        return EvalConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"invalid eval config {path}:\n{describe_errors(exc)}") from exc
