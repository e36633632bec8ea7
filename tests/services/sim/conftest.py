"""Small hand-built scenes whose geometry the tests can reason about exactly."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import scene_helpers
from scene_helpers import box

from sage.common.scene import Scene, SceneObject

SceneFactory = Callable[..., Scene]


@pytest.fixture
def room_scene() -> SceneFactory:
    """:func:`scene_helpers.room_scene`: one walled rectangular room holding the given objects."""
    return scene_helpers.room_scene


@pytest.fixture
def two_rooms() -> SceneFactory:
    """:func:`scene_helpers.two_rooms`: two 4 x 4 m rooms side by side, with a door between or none."""
    return scene_helpers.two_rooms


@pytest.fixture
def make_box() -> Callable[..., SceneObject]:
    """The :func:`box` helper, for tests (conftest modules cannot be imported by name)."""
    return box
