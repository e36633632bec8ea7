"""Where an SDF URI points, and the ``<model>`` an ``<include>`` brings in.

``model://NAME`` is looked up on the model search path in order, as Gazebo does; a model folder's
``model.config`` names its SDF file. Meshes, textures and material scripts use the same lookup,
so it is one object the reader and the visual reader share, together with the cache of included
model files (a model included many times is parsed once).
"""

from __future__ import annotations

import urllib.parse
import xml.etree.ElementTree as ET
from pathlib import Path

from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.sdf.elements import SUPPORTED_VERSIONS, check_version, parse_file, version


class ModelLocator:
    """Resolves URIs against the model search path and loads the model files that includes name."""

    def __init__(self, model_paths: list[Path], problems: ProblemLog) -> None:
        self.model_paths = model_paths
        self.problems = problems
        self._model_files: dict[Path, ET.Element] = {}

    def resolve_uri(self, uri: str, file: Path) -> Path | None:
        """A ``model://``, ``package://``, ``file://`` or relative URI as a path (None if not found)."""
        uri = urllib.parse.unquote(uri.strip())
        for scheme in ("model://", "package://"):
            if uri.startswith(scheme):
                name, _, rest = uri[len(scheme) :].partition("/")
                for directory in self.model_paths:
                    if (directory / name).is_dir():
                        return directory / name / rest if rest else directory / name
                return None
        if "://" in uri and not uri.startswith("file://"):
            return None
        path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
        return path if path.is_absolute() else file.parent / path

    def search_path(self) -> str:
        """The model search path as error messages show it."""
        return ", ".join(str(p) for p in self.model_paths) or "(empty)"

    def _model_file(self, directory: Path) -> Path:
        """The SDF file of a model folder: from ``model.config`` (highest version up to 1.7) or ``model.sdf``."""
        config = directory / "model.config"
        if config.is_file():
            try:
                entries = ET.parse(config).getroot().findall("sdf")
            except ET.ParseError as exc:
                raise ValueError(f"{config} is not valid XML: {exc}") from exc
            ranked = []
            for entry in entries:
                entry_version = version(entry.get("version")) or (0, 0)
                ranked.append(
                    (entry_version <= SUPPORTED_VERSIONS[-1], entry_version, (entry.text or "").strip())
                )
            ranked = [r for r in ranked if r[2]]
            if ranked:
                return directory / max(ranked)[2]
        if (directory / "model.sdf").is_file():
            return directory / "model.sdf"
        raise ValueError(
            f"model folder {directory} has neither a model.config naming an SDF file nor a model.sdf"
        )

    def include_root(
        self, include: ET.Element, file: Path, element: str
    ) -> tuple[ET.Element, Path, str] | None:
        """The ``<model>`` element an include names, its file and NAME; None (with an error) if missing."""
        uri = (include.findtext("uri") or "").strip()
        if not uri:
            self.problems.error(str(file), element, "<include> has no <uri>")
            return None
        target = self.resolve_uri(uri, file)
        if target is None or not target.exists():
            self.problems.error(
                str(file), element, f"model {uri!r} not found on the model search path: {self.search_path()}"
            )
            return None
        try:
            sdf_file = self._model_file(target) if target.is_dir() else target
            if sdf_file not in self._model_files:
                root = parse_file(sdf_file)
                check_version(root, sdf_file, self.problems)
                self._model_files[sdf_file] = root
        except ValueError as exc:
            self.problems.error(str(file), element, f"model {uri!r}: {exc}")
            return None
        model = self._model_files[sdf_file].find("model")
        if model is None:
            self.problems.error(str(sdf_file), "sdf", f"included as {uri!r} but holds no <model>")
            return None
        uri_name = target.name if target.is_dir() else target.stem
        return model, sdf_file, uri_name
