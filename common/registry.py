"""Backends chosen by name in config (DESIGN.md rule 4): one small registry used by every service.

Scorer, detector and memory each keep one :class:`BackendRegistry` next to their backend interface.
A factory is registered under the name a config's ``backend`` field holds and builds the backend from
that config (plus whatever else the service hands every backend, such as the memory's text embedder).
Factories of real models import their heavy packages inside the factory, so registering costs nothing
and only the chosen backend loads torch. A new backend, in this package or outside it, registers with
``@REGISTRY.register("name")``; an unknown name fails with the list of known ones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Concatenate, Generic, ParamSpec, Protocol, TypeVar


class NamesBackend(Protocol):
    """A config that names its backend (``ScorerConfig``, ``DetectorConfig``, ``MemoryConfig``)."""

    @property
    def backend(self) -> str: ...


C = TypeVar("C", bound=NamesBackend)
P = ParamSpec("P")
B = TypeVar("B")


class BackendRegistry(Generic[C, P, B]):
    """Backend factories by name: ``factory(config, *extra)`` builds the backend ``config.backend`` names."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[Concatenate[C, P], B]] = {}

    def register(
        self, name: str
    ) -> Callable[[Callable[Concatenate[C, P], B]], Callable[Concatenate[C, P], B]]:
        """Decorator: register ``factory`` under ``name`` (a second factory for one name is an error)."""

        def add(factory: Callable[Concatenate[C, P], B]) -> Callable[Concatenate[C, P], B]:
            if name in self._factories:
                raise ValueError(f"a {self.kind} backend named {name!r} is already registered")
            self._factories[name] = factory
            return factory

        return add

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._factories)

    def build(self, config: C, *args: P.args, **kwargs: P.kwargs) -> B:
        """The backend that ``config.backend`` names, built from ``config`` and the extra arguments."""
        factory = self._factories.get(config.backend)
        if factory is None:
            raise ValueError(
                f"unknown {self.kind} backend {config.backend!r}; known: {', '.join(self.names())}"
            )
        return factory(config, *args, **kwargs)
