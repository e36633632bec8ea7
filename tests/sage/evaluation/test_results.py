"""The results file survives interruption: torn last lines go, complete ones stay, damage is loud."""

from __future__ import annotations

from pathlib import Path

import pytest

from sage.evaluation.config import load_eval_config
from sage.evaluation.results import (
    ResultStore,
    config_digest,
    done_keys,
    finite_json,
    read_run_json,
    write_run_json,
)


def _rec(q: int) -> dict[str, object]:
    return {"arm": "a", "scene_seed": 1, "start_index": 0, "query_index": q, "success": True}


def test_append_and_load(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    for q in range(3):
        store.append(_rec(q))
    store.close()
    assert [r["query_index"] for r in ResultStore(tmp_path).load()] == [0, 1, 2]
    assert done_keys(ResultStore(tmp_path).load()) == {("a", 1, 0, q) for q in range(3)}


def test_torn_last_line_is_cut_off(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    store.append(_rec(0))
    store.close()
    with store.path.open("ab") as f:
        f.write(b'{"arm": "a", "scene_seed": 1, "sta')
    assert len(ResultStore(tmp_path).load()) == 1
    assert store.path.read_bytes().endswith(b"}\n")
    store = ResultStore(tmp_path)
    store.append(_rec(1))
    store.close()
    assert [r["query_index"] for r in ResultStore(tmp_path).load()] == [0, 1]


def test_missing_final_newline_is_restored(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text('{"arm": "a", "scene_seed": 1, "start_index": 0, "query_index": 0}')
    assert len(ResultStore(tmp_path).load()) == 1
    store = ResultStore(tmp_path)
    store.append(_rec(1))
    store.close()
    assert len(ResultStore(tmp_path).load()) == 2


def test_damage_in_the_middle_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "results.jsonl").write_text('{"arm": "a"\n{"arm": "a", "scene_seed": 1}\n')
    with pytest.raises(ValueError, match="line 1"):
        ResultStore(tmp_path).load()


def test_repeated_queries_keep_the_first(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    store.append({**_rec(0), "success": True})
    store.append({**_rec(0), "success": False})
    store.close()
    assert [r["success"] for r in ResultStore(tmp_path).load()] == [True]


def test_run_json_and_digest(tmp_path: Path) -> None:
    write_run_json(tmp_path, {"x": 1})
    assert read_run_json(tmp_path) == {"x": 1}
    assert read_run_json(tmp_path / "nothing") is None
    a = load_eval_config("smoke")
    assert config_digest(a) == config_digest(load_eval_config("smoke", ["workers=1"]))
    assert config_digest(a) != config_digest(load_eval_config("smoke", ["time_limit_s=41"]))


def test_finite_json() -> None:
    assert finite_json({"a": [1.0, float("nan")], "b": float("inf"), "c": "x"}) == {
        "a": [1.0, None],
        "b": None,
        "c": "x",
    }
