"""Top-down picture of a scene: rooms by type, walls, objects with labels, an optional trajectory."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from sage.common.scene import MeshData, Scene, polygon_area
from sage.services.sim.geometry import Solid, part_solid, wall_solid

ROOM_FILL = {
    "bedroom": "#dbe9f6",
    "bathroom": "#d5f0ee",
    "kitchen": "#fbeccf",
    "living room": "#f6dfe0",
    "dining room": "#efe3f6",
    "office": "#e6f2d9",
    "hallway": "#ececec",
    "unknown": "#f4f4f4",
}


def load_trajectory(path: str | Path) -> list[tuple[float, float]]:
    """Read a JSON list of ``[x, y]`` points (extra values per point, such as yaw, are ignored)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read trajectory {path}: {exc}") from exc
    if not isinstance(data, list) or not all(
        isinstance(p, list | tuple) and len(p) >= 2 and all(isinstance(v, int | float) for v in p[:2])
        for p in data
    ):
        raise ValueError(f"trajectory {path} must be a JSON list of [x, y] points")
    return [(float(p[0]), float(p[1])) for p in data]


def top_down_figure(
    scene: Scene,
    trajectory: Sequence[tuple[float, float]] | None = None,
    meshes: Mapping[str, MeshData] | None = None,
    labels: bool = True,
) -> Figure:
    """A matplotlib figure of the scene seen from above, in map coordinates (metres)."""
    (x0, y0), (x1, y1) = scene.bounds_xy()
    scale = 0.9
    fig = plt.figure(figsize=(max(4.0, (x1 - x0) * scale), max(3.0, (y1 - y0) * scale)))
    ax = fig.add_subplot(1, 1, 1)
    for room in scene.rooms:
        ax.add_patch(
            Polygon(room.polygon_xy, closed=True, facecolor=ROOM_FILL[room.room_type], edgecolor="none")
        )
        cx, cy = _centroid(room.polygon_xy)
        ax.text(
            cx,
            cy,
            room.room_type,
            ha="center",
            va="center",
            fontsize=11,
            color="#888888",
            alpha=0.8,
            zorder=1,
        )
    for wall in scene.walls:
        _draw_solid(ax, wall_solid(wall), facecolor="#333333", edgecolor="none", zorder=3)
    for obj in scene.objects:
        solids = sorted((part_solid(obj, p, meshes or {}) for p in obj.parts), key=lambda s: s.z_max_m)
        for solid in solids:
            _draw_solid(ax, solid, facecolor=solid.color_rgb, edgecolor="#222222", zorder=4, linewidth=0.4)
        if labels:
            ax.text(
                obj.pose.x_m,
                obj.pose.y_m,
                obj.category,
                ha="center",
                va="center",
                fontsize=6,
                zorder=6,
                bbox={"boxstyle": "round,pad=0.1", "facecolor": "white", "alpha": 0.6, "linewidth": 0},
            )
    if trajectory:
        xs, ys = zip(*trajectory, strict=True)
        ax.plot(xs, ys, color="#d62728", linewidth=1.5, zorder=7)
        ax.plot(xs[0], ys[0], "o", color="#2ca02c", markersize=6, zorder=8)
        ax.plot(xs[-1], ys[-1], "s", color="#d62728", markersize=6, zorder=8)
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"{scene.name}: {scene.kind}, {len(scene.rooms)} rooms, {scene.area_m2:.0f} m², {len(scene.objects)} objects"
    )
    fig.tight_layout()
    return fig


def save_top_down(
    scene: Scene,
    out: str | Path,
    trajectory: Sequence[tuple[float, float]] | None = None,
    meshes: Mapping[str, MeshData] | None = None,
    labels: bool = True,
) -> Path:
    """Write the top-down picture to a PNG file."""
    fig = top_down_figure(scene, trajectory, meshes, labels)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _centroid(polygon: list[tuple[float, float]]) -> tuple[float, float]:
    area = polygon_area(polygon)
    cx = cy = 0.0
    for (xa, ya), (xb, yb) in zip(polygon, polygon[1:] + polygon[:1], strict=True):
        cross = xa * yb - xb * ya
        cx += (xa + xb) * cross
        cy += (ya + yb) * cross
    return cx / (6 * area), cy / (6 * area)


def _draw_solid(ax: plt.Axes, solid: Solid, **style: object) -> None:
    if solid.shape == "cylinder":
        ax.add_patch(Circle(solid.center_xy, solid.size_m[0] / 2, **style))
    else:
        ax.add_patch(Polygon(solid.corners_xy(), closed=True, **style))
