"""Scene pieces shared by the hand-built test scenes (importable from any test: ``pythonpath`` in pyproject)."""

from __future__ import annotations

from sage.services.sim.scene import ObjectPose, Part, SceneObject, Wall

T = 0.1  # wall thickness


def walls_around(x0: float, y0: float, x1: float, y1: float) -> list[Wall]:
    """Four walls of thickness ``T`` centred on the rectangle's edges, overlapping at the corners."""
    h = T / 2
    return [
        Wall(start_xy=(x0 - h, y0), end_xy=(x1 + h, y0), thickness_m=T),
        Wall(start_xy=(x0 - h, y1), end_xy=(x1 + h, y1), thickness_m=T),
        Wall(start_xy=(x0, y0 - h), end_xy=(x0, y1 + h), thickness_m=T),
        Wall(start_xy=(x1, y0 - h), end_xy=(x1, y1 + h), thickness_m=T),
    ]


def box(
    object_id: int,
    x: float,
    y: float,
    size: tuple[float, float, float],
    category: str = "cabinet",
    yaw: float = 0.0,
    z: float = 0.0,
    color_name: str = "red",
    color_rgb: tuple[float, float, float] = (0.8, 0.1, 0.1),
) -> SceneObject:
    """A one-part box object standing at (x, y)."""
    return SceneObject(
        id=object_id,
        category=category,
        color_name=color_name,
        color_rgb=color_rgb,
        pose=ObjectPose(x_m=x, y_m=y, z_m=z, yaw_rad=yaw),
        parts=[Part(shape="box", size_m=size)],
    )
