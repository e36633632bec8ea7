"""The text encoder's caches: vectors independent of what else is encoded, kept on disk, no model when
every string is stored."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sage.common.text_encoder import EMBEDDING_DIM, EmbeddingStore, TextEncoder, cache_root


def unit(seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=EMBEDDING_DIM).astype(np.float32)
    return v / np.linalg.norm(v)


def test_the_store_keeps_vectors_and_ignores_what_it_cannot_trust(tmp_path: Path) -> None:
    store = EmbeddingStore(tmp_path / "store")
    assert store.get("a bed") is None
    store.put("a bed", unit(0))
    store.put("ein Bett \u00fcber dem Sofa", unit(1))
    assert np.array_equal(store.get("a bed"), unit(0))
    assert np.array_equal(store.get("ein Bett \u00fcber dem Sofa"), unit(1))
    assert not list((tmp_path / "store").glob("*.tmp"))  # written atomically, nothing left behind
    path = store._path("a bed")
    path.write_bytes(b"not a numpy file")
    assert store.get("a bed") is None
    np.save(path, np.zeros(3, dtype=np.float32))
    assert store.get("a bed") is None  # wrong shape
    np.save(path, np.full(EMBEDDING_DIM, np.nan, dtype=np.float32))
    assert store.get("a bed") is None  # not finite
    np.save(path, 2.0 * unit(0))
    assert store.get("a bed") is None  # not unit norm


def test_an_unwritable_store_costs_speed_not_the_answer(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    store = EmbeddingStore(blocker / "store")  # a folder under a file cannot be made
    store.put("a bed", unit(0))
    assert store.get("a bed") is None


def test_the_cache_folder_follows_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SAGE_CACHE_DIR", str(tmp_path / "sage"))
    assert cache_root() == tmp_path / "sage"
    monkeypatch.delenv("SAGE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "sage"


@pytest.mark.slow
def test_the_stored_vectors_are_the_ones_a_fresh_model_gives(tmp_path: Path) -> None:
    """The real model (seconds to load): each string is encoded alone, so its vector does not depend on
    what was encoded with it; a second encoder finds every string in the store and never loads it."""
    texts = ["a bed", "a door leading to a bedroom with a large wardrobe", "sofa"]
    store = EmbeddingStore(tmp_path / "store")
    first = TextEncoder(store=store)
    together = first.encode(texts)
    alone = np.stack([TextEncoder().encode([t])[0] for t in texts])
    assert np.array_equal(together, alone)
    second = TextEncoder(store=store)
    assert np.array_equal(second.encode(texts[::-1]), together[::-1])
    assert second._model is None
    assert np.linalg.norm(together, axis=1) == pytest.approx(1.0, abs=1e-5)
