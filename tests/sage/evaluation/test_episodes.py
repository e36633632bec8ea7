"""Episode planning: the same seeded targets for every arm, distinct, from the scene's categories."""

from __future__ import annotations

from sage.evaluation.episodes import pending, plan_episodes, sample_queries

CATEGORIES = ["bed", "chair", "sofa", "toilet", "tv", "plant", "sink"]


def test_queries_are_seeded_distinct_and_present() -> None:
    a = sample_queries(CATEGORIES, 5, 42, 2000, 0)
    assert a == sample_queries(list(reversed(CATEGORIES)), 5, 42, 2000, 0)
    assert len(set(a)) == 5 and set(a) <= set(CATEGORIES)
    assert a != sample_queries(CATEGORIES, 5, 42, 2000, 1)
    assert sample_queries(["bed", "sofa"], 5, 42, 1, 0) in (("bed", "sofa"), ("sofa", "bed"))


def test_every_arm_gets_the_same_episodes_in_interleaved_order() -> None:
    episodes = plan_episodes(["x", "y"], [(1, CATEGORIES), (2, CATEGORIES)], 2, 3, 42)
    assert [e.arm for e in episodes[:4]] == ["x", "y", "x", "y"]
    assert len(episodes) == 8
    by_arm = {
        arm: [(e.scene_seed, e.start_index, e.queries) for e in episodes if e.arm == arm] for arm in "xy"
    }
    assert by_arm["x"] == by_arm["y"]
    assert episodes[0].episode_id == "x/1/0"


def test_pending_keeps_unfinished_episodes() -> None:
    episodes = plan_episodes(["x"], [(1, CATEGORIES)], 2, 2, 42)
    done = {("x", 1, 0, 0), ("x", 1, 0, 1), ("x", 1, 1, 0)}
    assert [e.start_index for e in pending(episodes, done)] == [1]
    assert pending(episodes, done | {("x", 1, 1, 1)}) == []
