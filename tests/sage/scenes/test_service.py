"""The stack's simulator service: generated home without scene_dir, the directory's scene with one."""

from __future__ import annotations

from pathlib import Path

import pytest

from sage.common.errors import SageError
from sage.common.scene import save_scene
from sage.registry import service_class
from sage.scenes.generator import generate_scene
from sage.scenes.service import SeededSimService
from sage.services.sim.adapter import SimService, SimServiceConfig


def test_sage_run_sim_starts_the_seeded_service() -> None:
    assert service_class("sim") is SeededSimService


def test_without_scene_dir_it_simulates_the_home_of_scene_seed() -> None:
    scene, meshes = SeededSimService(SimServiceConfig(scene_seed=2)).load_scene()
    assert scene == generate_scene(2)
    assert meshes is None


def test_with_scene_dir_it_reads_the_directory(tmp_path: Path) -> None:
    save_scene(generate_scene(3), tmp_path)
    scene, _ = SeededSimService(SimServiceConfig(scene_dir=str(tmp_path), scene_seed=2)).load_scene()
    assert scene == generate_scene(3)


def test_the_service_alone_does_not_generate() -> None:
    with pytest.raises(SageError, match="no scene_dir"):
        SimService(SimServiceConfig(scene_seed=2)).load_scene()
