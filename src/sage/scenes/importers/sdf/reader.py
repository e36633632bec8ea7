"""An SDF world (or model file) read into models and links: inline models, includes, nesting, poses.

A world and a model are read alike: each is a scope whose models, includes and ``<frame>``s are
collected first (a pose may name any of them through ``relative_to``), then placed. Links' visuals
go to :class:`~.visuals.VisualReader`, URIs and included files to :class:`~.uris.ModelLocator`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.sdf.elements import check_version, parse_file, report_unknown
from sage.scenes.importers.sdf.frames import Frame, Scope
from sage.scenes.importers.sdf.tree import ImportedLink, ImportedModel, ImportedWorld
from sage.scenes.importers.sdf.uris import ModelLocator
from sage.scenes.importers.sdf.visuals import VisualReader

_WORLD_SKIPPED = {
    "physics", "scene", "gui", "light", "plugin", "gravity", "magnetic_field", "atmosphere",
    "spherical_coordinates", "wind", "audio", "state", "joint",
}  # fmt: skip
_MODEL_HANDLED = {
    "pose", "link", "static", "self_collide", "allow_auto_disable", "enable_wind", "joint", "plugin", "gripper",
}  # fmt: skip
_INCLUDE_SKIPPED = {"static", "plugin"}


def read_world(path: Path, model_paths: Sequence[Path], problems: ProblemLog) -> ImportedWorld:
    """Read an SDF world (or model) file; ``model_paths`` is the search path for ``model://`` URIs."""
    return _SdfReader(list(model_paths), problems).world(path)


@dataclass(frozen=True)
class _Placement:
    """A model to place: its element and file, its element path, name, URI NAME and pose element."""

    model: ET.Element
    file: Path
    element: str
    name: str
    uri_name: str | None
    pose: ET.Element | None


class _SdfReader:
    def __init__(self, model_paths: list[Path], problems: ProblemLog) -> None:
        self.problems = problems
        self.locator = ModelLocator(model_paths, problems)
        self.visuals = VisualReader(self.locator, problems)

    def world(self, path: Path) -> ImportedWorld:
        root = parse_file(path)
        check_version(root, path, self.problems)
        file = str(path)
        world = root.find("world")
        if world is None:
            if root.find("model") is None:
                raise ValueError(f"{path} holds neither a <world> nor a <model>")
            world, name, element = root, path.stem, "sdf"
        else:
            name = world.get("name", path.stem)
            element = f"world[{name}]"
        scope = Scope(np.eye(4), file, element, world_level=True)
        placements = self._placements(world, scope, path, element, _WORLD_SKIPPED)
        models = [m for p in placements for m in [self._place(p, scope)] if m is not None]
        return ImportedWorld(name=name, file=file, models=tuple(models))

    def _placements(
        self, parent: ET.Element, scope: Scope, file: Path, element: str, handled: set[str]
    ) -> list[_Placement]:
        """The models and includes of a world or model; ``<frame>``s are registered in ``scope``.

        ``handled`` names the other children the caller reads or passes over on purpose.
        """
        placements = []
        for child in parent:
            tag = child.tag
            if tag == "model":
                name = child.get("name", "")
                placement = _Placement(
                    child, file, f"{element}/model[{name}]", name, None, child.find("pose")
                )
            elif tag == "include":
                found = self._include(child, file, element)
                if found is None:
                    continue
                placement = found
            elif tag == "frame":
                name = child.get("name", "")
                scope.frames[name] = Frame(
                    child.find("pose"), child.get("attached_to") or None, f"{element}/frame[{name}]"
                )
                continue
            else:
                if tag not in handled:
                    report_unknown(self.problems, file, f"{element}/{tag}", tag)
                continue
            scope.frames.setdefault(placement.name, Frame(placement.pose, None, placement.element))
            placements.append(placement)
        return placements

    def _include(self, include: ET.Element, file: Path, parent_element: str) -> _Placement | None:
        """An ``<include>`` as a placement, its element path named by its name (or URI until known)."""
        given = (include.findtext("name") or "").strip()
        element = f"{parent_element}/include[{given or (include.findtext('uri') or '').strip()}]"
        found = self.locator.include_root(include, file, element)
        if found is None:
            return None
        model, model_file, uri_name = found
        for sub in include:
            if sub.tag not in {"uri", "name", "pose", *_INCLUDE_SKIPPED}:
                self.problems.error(
                    str(file), f"{element}/{sub.tag}", f"<{sub.tag}> in an <include> is not supported"
                )
        name = given or model.get("name", uri_name)
        pose = include.find("pose")
        return _Placement(
            model,
            model_file,
            f"{parent_element}/include[{name}]",
            name,
            uri_name,
            pose if pose is not None else model.find("pose"),
        )

    def _place(self, placement: _Placement, scope: Scope) -> ImportedModel | None:
        try:
            T_world = scope.pose(placement.pose, None)
        except ValueError as exc:
            self.problems.error(str(placement.file), f"{placement.element}/pose", str(exc))
            return None
        return self._model(placement, T_world)

    def _model(self, placement: _Placement, T_world: np.ndarray) -> ImportedModel:
        model, file, element = placement.model, placement.file, placement.element
        scope = Scope(T_world, str(file), element, world_level=False)
        for link in model.findall("link"):
            link_name = link.get("name", "")
            scope.frames[link_name] = Frame(link.find("pose"), None, f"{element}/link[{link_name}]")
        placements = self._placements(model, scope, file, element, _MODEL_HANDLED)
        links = []
        for link in model.findall("link"):
            link_name = link.get("name", "")
            link_element = f"{element}/link[{link_name}]"
            try:
                T_link = scope.frame(link_name)
            except ValueError as exc:
                self.problems.error(str(file), f"{link_element}/pose", str(exc))
                continue
            links.append(
                ImportedLink(link_name, tuple(self.visuals.visuals(link, scope, T_link, file, link_element)))
            )
        nested = tuple(m for p in placements for m in [self._place(p, scope)] if m is not None)
        return ImportedModel(
            placement.name, placement.uri_name, str(file), element, T_world, tuple(links), nested
        )
