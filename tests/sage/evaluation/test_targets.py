"""Open-vocabulary targets: phrases map to sets of categories, and the judge accepts any of them."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from sage.evaluation.config import load_eval_config, stack_config
from sage.evaluation.episode import EpisodeTask
from sage.evaluation.harness import plan
from sage.evaluation.judge import judge
from sage.evaluation.oracle import run_oracle_query
from sage.evaluation.results import config_digest
from sage.evaluation.targets import TargetMapping, resolve_target, target_vocabulary
from sage.scenes.generator import generate_scene
from sage.services.sim.core import SimCore

VOCABULARY = target_vocabulary()
START = (1.0, 2.0, 0.0)


class PhraseEncoder:
    """Categories on their own axes; listed phrases at given cosines to some of them."""

    def __init__(self, near: dict[str, dict[str, float]]) -> None:
        self.near = near
        self.calls = 0

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        self.calls += 1
        out = np.zeros((len(texts), 512), dtype=np.float32)
        for row, text in enumerate(texts):
            if text in VOCABULARY:
                out[row, VOCABULARY.index(text)] = 1.0
                continue
            for category, cosine in self.near.get(text, {}).items():
                out[row, VOCABULARY.index(category)] = cosine
            out[row, 511] = math.sqrt(max(0.0, 1.0 - float(np.sum(out[row] ** 2))))
        return out


def test_names_tables_and_explicit_mappings_need_no_encoder() -> None:
    def no_encoder() -> PhraseEncoder:
        raise AssertionError("the encoder must not be loaded for these")

    assert resolve_target("TV", VOCABULARY, no_encoder) == TargetMapping(
        "TV", ("tv",), "category", "a category name"
    )
    television = resolve_target("a television", VOCABULARY, no_encoder)
    assert (television.categories, television.method) == (("tv",), "word table")
    assert (
        television.describe()
        == "'a television' -> tv (word table: head noun 'television' (modifiers: a) -> tv)"
    )
    assert resolve_target("the red armchair", VOCABULARY, no_encoder).categories == ("armchair",)
    explicit = resolve_target(
        "Somewhere to  sleep", VOCABULARY, no_encoder, {"somewhere to sleep": ["bed", "sofa"]}
    )
    assert (explicit.categories, explicit.method) == (("bed", "sofa"), "config")


def test_phrases_go_to_the_embedding_with_a_margin() -> None:
    encoder = PhraseEncoder(
        {
            "something to sleep on": {"bed": 0.53, "sofa": 0.50, "nightstand": 0.40},
            "the lamp next to the bed": {"lamp": 0.71, "bed": 0.53},
            "a jersey barrier": {"curtain": 0.38},
        }
    )
    sleep = resolve_target("something to sleep on", VOCABULARY, lambda: encoder)
    assert (sleep.categories, sleep.method) == (("bed", "sofa"), "embedding")
    assert sleep.detail == "nearest bed 0.53, sofa 0.50, nightstand 0.40; within 0.05 of the best"
    # a preposition keeps the word table (which would say "bed", the last noun) out of it
    assert resolve_target("the lamp next to the bed", VOCABULARY, lambda: encoder).categories == ("lamp",)
    with pytest.raises(
        ValueError, match=r"names no category: nearest curtain 0.38.*map the phrase explicitly"
    ):
        resolve_target("a jersey barrier", VOCABULARY, lambda: encoder)
    with pytest.raises(ValueError, match="unknown categories"):
        resolve_target("x", VOCABULARY, None, {"x": ["spaceship"]})
    with pytest.raises(ValueError, match="non-empty"):
        resolve_target("  ", VOCABULARY)


def test_any_instance_of_a_mapped_category_succeeds(corridor_sim: SimCore) -> None:
    """Declared found 0.7 m from the chair, facing it: a failure for "bed", a success for a phrase
    naming bed and chair; the shortest path then runs to the nearer of them (the chair)."""
    final = (1.0, 2.6, math.pi / 2)
    bed_only = judge(corridor_sim, "bed", "bed", "found", "", START, final, 1.0, 5.0)
    assert not bed_only.success and bed_only.failure_mode == "stopped_at_wrong_object"
    seat = TargetMapping("somewhere to rest", ("bed", "chair"), "config", "explicit mapping")
    verdict = judge(corridor_sim, seat, "somewhere to rest", "found", "", START, final, 1.0, 5.0)
    assert verdict.success and verdict.categories == ("bed", "chair")
    assert verdict.target_mapping == "'somewhere to rest' -> bed | chair (config: explicit mapping)"
    assert verdict.shortest_path_m < bed_only.shortest_path_m
    assert verdict.to_json()["categories"] == ["bed", "chair"]


def test_the_oracle_drives_to_the_nearest_mapped_category(fresh_corridor_sim: SimCore) -> None:
    seat = TargetMapping("somewhere to rest", ("bed", "chair"), "config", "explicit mapping")
    run = run_oracle_query(fresh_corridor_sim, seat, time_limit_s=60.0, step_s=0.1)
    verdict = judge(
        fresh_corridor_sim, seat, run.prompt, run.outcome, run.reason, run.start_pose, run.final_pose,
        run.path_length_m, run.sim_time_s,
    )  # fmt: skip
    assert run.prompt == "somewhere to rest" and verdict.success
    assert verdict.distance_to_target_m <= 1.0 and run.path_length_m < 2.5  # the chair, not the bed


def test_evaluation_configs_search_for_phrases(tmp_path: Path) -> None:
    path = tmp_path / "phrases.yaml"
    path.write_text(
        "name: phrases\nsplit: dev\nnum_scenes: 2\nstarts_per_scene: 1\nqueries_per_episode: 2\n"
        "targets: ['a television', 'somewhere to sleep', 'a toilet']\n"
        "target_categories: {somewhere to sleep: [bed, sofa]}\n"
        "arms: [{name: oracle, policy: oracle}]\n"
    )
    config = load_eval_config(str(path), [])
    episodes = plan(config)
    assert episodes
    names = {"a television": {"tv"}, "somewhere to sleep": {"bed", "sofa"}, "a toilet": {"toilet"}}
    for episode in episodes:
        present = set(generate_scene(episode.scene_seed).categories())
        assert episode.queries and set(episode.queries) <= set(names)
        assert all(names[q] & present for q in episode.queries)
    mapping = TargetMapping("somewhere to sleep", ("bed", "sofa"), "config", "explicit mapping")
    arm = config.arms[0]
    task = EpisodeTask(
        episodes[0], arm, stack_config(config, arm), 0.1, 10.0, frozenset(), {mapping.phrase: mapping}
    )
    assert EpisodeTask.from_json(task.to_json()).targets == task.targets


def test_configs_without_phrases_keep_their_digest() -> None:
    """Runs started before the open-vocabulary fields existed must still resume."""
    plain = load_eval_config("smoke", [])
    data = plain.model_dump(mode="json", exclude={"workers", "targets", "target_categories", "home_changes"})
    assert config_digest(plain) == hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    phrases = plain.model_copy(update={"targets": ["a television"]})
    assert config_digest(phrases) != config_digest(plain)


def test_the_demo_maps_its_targets_and_refuses_what_the_home_lacks() -> None:
    from sage.demo import map_targets

    mappings = map_targets(["a television", "bed"], generate_scene(4))
    assert {p: m.categories for p, m in mappings.items()} == {"a television": ("tv",), "bed": ("bed",)}
    with pytest.raises(ValueError, match=r"scene home-1 has no tv \(for 'a television'\); it has "):
        map_targets(["a television"], generate_scene(1))
