"""What went wrong during an import, said with the file and the element it happened in.

An importer meets two kinds of trouble: *errors* (a missing mesh, an element it cannot turn into
geometry) that lose part of the world, and *warnings* (a texture it could not read, an unknown
material script) that only lose a colour. By default the first error stops the import with a
:class:`SceneImportError`; with ``keep_going`` the importer records it, skips the element and goes
on with the rest, and the report lists every problem.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Literal

log = logging.getLogger(__name__)

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class ImportProblem:
    """One problem: where (file and element path inside it) and what."""

    severity: Severity
    file: str
    element: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.element}" if self.element else self.file
        return f"{where}: {self.message}"


class SceneImportError(ValueError):
    """An import that cannot go on; the message names the file and the element."""

    def __init__(self, problem: ImportProblem) -> None:
        super().__init__(f"{problem} (rerun with --keep-going to skip it and import the rest)")
        self.problem = problem


@dataclass
class ProblemLog:
    """Collects problems; raises on the first error unless ``keep_going``."""

    keep_going: bool = False
    problems: list[ImportProblem] = field(default_factory=list)

    def error(self, file: str, element: str, message: str) -> None:
        """Record an error; raise :class:`SceneImportError` unless the import keeps going."""
        problem = ImportProblem("error", file, element, message)
        if not self.keep_going:
            raise SceneImportError(problem)
        log.error("%s (skipped)", problem)
        self.problems.append(problem)

    def warning(self, file: str, element: str, message: str) -> None:
        """Record a warning; the import always goes on."""
        problem = ImportProblem("warning", file, element, message)
        log.warning("%s", problem)
        self.problems.append(problem)

    @property
    def errors(self) -> list[ImportProblem]:
        return [p for p in self.problems if p.severity == "error"]
