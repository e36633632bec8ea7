"""Episodes: a scene, a start pose and a sequence of target queries (DESIGN.md section 7).

The queries of an episode are drawn without replacement from the categories present in the scene, by a
generator seeded with ``(query_seed, scene_seed, start_index)``: every arm of an experiment searches the
same targets in the same order from the same start (thesis section 4.5: "queried in a fixed random
order", global seed 42). The start pose is the simulator's seeded random navigable pose for sim seed
``start_index``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

QueryKey = tuple[str, int, int, int]
"""(arm, scene_seed, start_index, query_index): what identifies one result line."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of one arm."""

    arm: str
    scene_seed: int
    start_index: int
    queries: tuple[str, ...]

    @property
    def episode_id(self) -> str:
        return episode_id(self.arm, self.scene_seed, self.start_index)

    def query_keys(self) -> list[QueryKey]:
        return [(self.arm, self.scene_seed, self.start_index, q) for q in range(len(self.queries))]


def episode_id(arm: str, scene_seed: int, start_index: int) -> str:
    """A stable label of an episode: ``arm/scene/start``."""
    return f"{arm}/{scene_seed}/{start_index}"


def sample_queries(
    categories: Sequence[str], count: int, query_seed: int, scene_seed: int, start_index: int
) -> tuple[str, ...]:
    """``count`` distinct categories (fewer if the scene has fewer), in a seeded random order."""
    pool = sorted(set(categories))
    if not pool:
        raise ValueError(f"scene {scene_seed} has no object categories to search for")
    rng = np.random.default_rng([query_seed, scene_seed, start_index])
    picks = rng.permutation(len(pool))[: min(count, len(pool))]
    return tuple(pool[int(i)] for i in picks)


def plan_episodes(
    arms: Sequence[str],
    scenes: Iterable[tuple[int, Sequence[str]]],
    starts_per_scene: int,
    queries_per_episode: int,
    query_seed: int,
) -> list[EpisodeSpec]:
    """Every (scene, start) episode for every arm, scene-major then start then arm.

    Arms are innermost so that a run cut short still holds comparable episodes of every arm.
    ``scenes`` gives each scene seed with the categories present in it.
    """
    out: list[EpisodeSpec] = []
    for scene_seed, categories in scenes:
        for start in range(starts_per_scene):
            queries = sample_queries(categories, queries_per_episode, query_seed, scene_seed, start)
            out.extend(EpisodeSpec(arm, scene_seed, start, queries) for arm in arms)
    return out


def pending(episodes: Sequence[EpisodeSpec], done: set[QueryKey]) -> list[EpisodeSpec]:
    """Episodes with at least one query not yet in ``done`` (an interrupted run resumes these).

    An unfinished episode runs again from its first query, because memory carries over between its
    queries; the queries already recorded are not written twice (see ``harness``).
    """
    return [e for e in episodes if any(k not in done for k in e.query_keys())]
