"""Changing homes in an episode: the changes travel with the task, repeat for every arm, and are recorded."""

from __future__ import annotations

from typing import Any

from sage.evaluation.config import ArmConfig, load_eval_config
from sage.evaluation.episode import EpisodeTask, run_episode
from sage.evaluation.episodes import EpisodeSpec
from sage.evaluation.results import config_digest
from sage.scenes.generator import generate_scene
from sage.services.sim.core import SimCore
from sage.services.sim.home_changes import HomeChangeConfig
from sage.stack import StackConfig

SCENE_SEED = 2000
QUERIES = ("bed", "sofa", "toilet")
CHANGES = HomeChangeConfig(moves=2, removals=1, additions=1, seed=7)


def _task(arm: str, start_index: int, changes: HomeChangeConfig = CHANGES) -> EpisodeTask:
    return EpisodeTask(
        spec=EpisodeSpec(arm, SCENE_SEED, start_index, QUERIES),
        arm=ArmConfig(name=arm, policy="oracle"),
        stack=StackConfig(),
        step_s=0.1,
        time_limit_s=20.0,
        skip=frozenset(),
        home_changes=changes,
    )


def test_home_changes_travel_with_the_task() -> None:
    task = _task("oracle", 0)
    assert EpisodeTask.from_json(task.to_json()).home_changes == CHANGES


def test_every_arm_of_an_episode_sees_the_same_changes_wherever_its_robot_is() -> None:
    def changes(task: EpisodeTask, start: int) -> list[list[dict[str, Any]]]:
        sim = SimCore(generate_scene(SCENE_SEED), task.stack.sim, start)
        rng = task.change_rng()
        drawn = [task.change_home(sim, i, rng)["home_changes"] for i in range(len(QUERIES))]
        return [[{k: v for k, v in c.items() if k != "applied"} for c in cs] for cs in drawn]  # robot's part

    a, b = changes(_task("one", 0), 0), changes(_task("two", 0), 5)  # other start poses, same episode
    assert a == b
    assert a[0] == [] and all(len(c) == 4 for c in a[1:])
    assert any(c["kind"] == "move" and c["category"] in QUERIES[1:] for c in a[1]), (
        "moves favour later targets"
    )
    other = changes(_task("one", 1), 0)
    assert other != a, "another start of the same scene is another episode"


def test_a_changing_home_is_judged_against_where_things_are_now() -> None:
    records: list[dict[str, Any]] = []
    run_episode(_task("oracle", 0), records.append)
    assert [r["query_index"] for r in records] == [0, 1, 2]
    assert records[0]["home_changes"] == []
    assert all(len(r["home_changes"]) == 4 for r in records[1:])
    moved = {c["category"] for c in records[1]["home_changes"] if c["kind"] == "move" and c["applied"]}
    assert QUERIES[1] in moved, "this episode moves the second query's target before it is searched"
    assert all(r["success"] for r in records), "the oracle goes to where the targets are now"
    assert records[1]["target_changed"] and records[1]["stale_places"] >= 1
    assert all(r["stale_time_s"] >= 0.0 for r in records) and not records[0]["target_changed"]
    static: list[dict[str, Any]] = []
    run_episode(_task("oracle", 0, HomeChangeConfig()), static.append)
    assert all("home_changes" not in r for r in static), "a static home's records are what they were"


def test_a_static_home_keeps_the_config_digest_and_a_changing_one_does_not() -> None:
    config = load_eval_config("smoke")
    same = config.model_copy(update={"home_changes": HomeChangeConfig(seed=5)})
    changing = config.model_copy(update={"home_changes": CHANGES})
    assert config_digest(same) == config_digest(config) != config_digest(changing)
