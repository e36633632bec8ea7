"""Pictures of the coordinator's state: value map, exploration map, relevance maps, nodes and trajectory.

``render_views`` draws a :class:`CoordinatorSnapshot` into PNG files with matplotlib's Agg canvas (no
pyplot, no global backend switch), so it works in any process, headless; ``views_message`` wraps the
same pictures as the ``search/view`` reply (what ``sage view`` writes).
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from PIL import Image as PilImage

from sage.common.geometry.grid import FREE, OCCUPIED, GridGeometry
from sage.common.schemas import Header, Image, ImageSet

from .core import CoordinatorSnapshot
from .nodes import SearchNode

_OCCUPANCY_CMAP = ListedColormap(["#b8b8b8", "#ffffff", "#202020"])  # unknown, free, occupied
_SOURCE_STYLE = {"frontier": ("o", "tab:cyan"), "memory": ("s", "tab:purple"), "detection": ("*", "tab:red")}


def _extent(geometry: GridGeometry) -> tuple[float, float, float, float]:
    x0, y0 = geometry.origin_x_m, geometry.origin_y_m
    return (x0, x0 + geometry.cols * geometry.resolution_m, y0, y0 + geometry.rows * geometry.resolution_m)


def _occupancy_layer(grid: np.ndarray) -> np.ndarray:
    layer = np.zeros(grid.shape, dtype=np.int8)
    layer[grid == FREE] = 1
    layer[grid == OCCUPIED] = 2
    return layer


def _draw_grid(ax: Axes, grid: np.ndarray, geometry: GridGeometry, alpha: float = 1.0) -> None:
    ax.imshow(
        _occupancy_layer(grid),
        cmap=_OCCUPANCY_CMAP,
        vmin=0,
        vmax=2,
        origin="lower",
        extent=_extent(geometry),
        interpolation="nearest",
        alpha=alpha,
    )


def _draw_walls(ax: Axes, occupancy: np.ndarray, geometry: GridGeometry) -> None:
    walls = np.ma.masked_where(occupancy != OCCUPIED, np.ones(occupancy.shape))
    ax.imshow(
        walls,
        cmap=ListedColormap(["#000000"]),
        origin="lower",
        extent=_extent(geometry),
        interpolation="nearest",
    )


def _draw_nodes(ax: Axes, nodes: Sequence[SearchNode], label_scores: bool = False) -> None:
    for source, (marker, color) in _SOURCE_STYLE.items():
        chosen = [n for n in nodes if n.source == source]
        if not chosen:
            continue
        xy = np.array([n.xy for n in chosen])
        filled = np.array([n.observed for n in chosen])
        ax.scatter(
            xy[filled, 0],
            xy[filled, 1],
            marker=marker,
            c=color,
            s=40,
            edgecolors="k",
            linewidths=0.5,
            label=f"{source} ({len(chosen)})",
        )
        ax.scatter(xy[~filled, 0], xy[~filled, 1], marker=marker, facecolors="none", edgecolors=color, s=40)
        if label_scores:
            for n in chosen:
                ax.annotate(f"{n.score:.2f}", n.xy, fontsize=6, xytext=(3, 3), textcoords="offset points")


def _draw_robot(ax: Axes, snapshot: CoordinatorSnapshot) -> None:
    if snapshot.trajectory.shape[0]:
        ax.plot(
            snapshot.trajectory[:, 0],
            snapshot.trajectory[:, 1],
            "-",
            color="tab:orange",
            lw=1.2,
            label="trajectory",
        )
    if snapshot.robot_pose is not None:
        x, y, yaw = snapshot.robot_pose
        ax.arrow(
            x,
            y,
            0.5 * np.cos(yaw),
            0.5 * np.sin(yaw),
            width=0.06,
            color="tab:green",
            length_includes_head=True,
        )
    if snapshot.goal is not None:
        ax.plot(snapshot.goal[0], snapshot.goal[1], "x", color="tab:green", ms=10, mew=2, label="goal")


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def _new_axes(title: str) -> tuple[Figure, Axes]:
    fig = Figure(figsize=(7, 7))
    ax = fig.add_subplot()
    ax.set_title(title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    return fig, ax


def render_views(snapshot: CoordinatorSnapshot, out_dir: str | Path) -> list[Path]:
    """Write the snapshot's maps as PNGs into ``out_dir``; returns the files written.

    ``overview.png``: SLAM map, trajectory, every node set and the goal; ``exploration_map.png``: the
    task's exploration map with frontier nodes (hollow: not observed yet); ``value_map_<k>.png``: each
    prompt's value channel over the walls, unobserved cells blank; ``relevance_<name>.png``: each
    relevance map with the nodes it filters.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    geometry, occupancy = snapshot.geometry, snapshot.occupancy
    if geometry is None or occupancy is None:
        return written
    all_nodes = [*snapshot.frontier_nodes, *snapshot.memory_nodes, *snapshot.detection_nodes]

    fig, ax = _new_axes("overview")
    _draw_grid(ax, occupancy, geometry)
    _draw_robot(ax, snapshot)
    _draw_nodes(ax, all_nodes)
    ax.legend(loc="upper right", fontsize=7)
    written.append(_save(fig, out / "overview.png"))

    if snapshot.exploration_map is not None:
        fig, ax = _new_axes("exploration map and frontiers")
        _draw_grid(ax, snapshot.exploration_map, geometry)
        _draw_robot(ax, snapshot)
        _draw_nodes(ax, snapshot.frontier_nodes, label_scores=True)
        written.append(_save(fig, out / "exploration_map.png"))

    if snapshot.value_maps is not None and snapshot.confidence is not None:
        for k, prompt in enumerate(snapshot.prompts or ("value",)):
            fig, ax = _new_axes(f"value map: {prompt!r}")
            values = np.ma.masked_where(snapshot.confidence <= 0.0, snapshot.value_maps[k])
            image = ax.imshow(
                values, cmap="inferno", origin="lower", extent=_extent(geometry), interpolation="nearest"
            )
            fig.colorbar(image, ax=ax, shrink=0.8, label="value")
            _draw_walls(ax, occupancy, geometry)
            _draw_robot(ax, snapshot)
            _draw_nodes(ax, snapshot.candidates, label_scores=True)
            written.append(_save(fig, out / f"value_map_{k}.png"))

    filtered = {
        "exploration": snapshot.frontier_nodes,
        "memory": snapshot.memory_nodes,
        "detection": snapshot.detection_nodes,
    }
    for name, rmap in snapshot.relevance_maps.items():
        fig, ax = _new_axes(f"relevance map: {name}")
        image = ax.imshow(
            rmap, cmap="viridis", origin="lower", extent=_extent(geometry), interpolation="nearest"
        )
        fig.colorbar(image, ax=ax, shrink=0.8, label="relevance")
        _draw_walls(ax, occupancy, geometry)
        _draw_robot(ax, snapshot)
        _draw_nodes(ax, filtered.get(name, []))
        written.append(_save(fig, out / f"relevance_{name}.png"))
    return written


def views_message(snapshot: CoordinatorSnapshot, header: Header) -> ImageSet:
    """The pictures of :func:`render_views` as PNG images keyed by name (the ``search/view`` reply)."""
    with tempfile.TemporaryDirectory() as tmp:
        images = {}
        for path in render_views(snapshot, tmp):
            with PilImage.open(path) as picture:
                width, height = picture.size
            images[path.stem] = Image(
                header=header, encoding="png", width=width, height=height, data=path.read_bytes()
            )
    return ImageSet(images=images)
