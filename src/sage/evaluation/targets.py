"""Open-vocabulary targets: which object categories a target phrase names.

The robot is asked in words ("a television", "something to sleep on"); the judge needs categories
to find the instances that count. A phrase maps to a *set* of categories, by the first rule that
applies, and the mapping is reported with every judgement:

1. **config**: an explicit mapping (``target_categories`` in an evaluation config), phrase to list;
2. **category**: the phrase is a category name ("tv");
3. **word table**: a plain noun phrase whose last words the importers' word table knows
   (:func:`~sage.scenes.importers.labels.head_noun`): "a television" -> tv, "the red armchair" ->
   armchair. Phrases with a preposition ("the lamp next to the bed") are left to the embedding,
   because their head noun is not their last word;
4. **embedding**: the phrase against every category in the shared text encoder's space
   (all-MiniLM-L6-v2); the nearest counts if its cosine reaches ``floor``, together with every
   category within ``margin`` of it (a phrase halfway between bed and sofa names both).

Otherwise the phrase is refused with the nearest categories, so the user can add a mapping. Success is
then judged against any instance of any mapped category.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sage.scenes.categories import CATEGORIES
from sage.scenes.importers.labels import STRUCTURE, TextEncoderLike, head_noun, name_words

TARGET_SIMILARITY_FLOOR = 0.45
"""Least cosine for a phrase to name a category by embedding (measured: "something to sleep on" ->
bed 0.53, "something to watch movies on" -> tv 0.51; "a jersey barrier" names nothing at 0.38)."""

TARGET_SIMILARITY_MARGIN = 0.05
"""Categories this close to the best one are named too."""

PREPOSITIONS = frozenset(
    {"on", "in", "at", "to", "of", "for", "with", "near", "next", "by", "under", "behind", "beside", "from"}
)  # fmt: skip

MappingMethod = Literal["config", "category", "word table", "embedding"]


@dataclass(frozen=True)
class TargetMapping:
    """The categories a target phrase names and how that was decided."""

    phrase: str
    categories: tuple[str, ...]
    method: MappingMethod
    detail: str

    def describe(self) -> str:
        return f"{self.phrase!r} -> {' | '.join(self.categories)} ({self.method}: {self.detail})"

    def to_json(self) -> dict[str, Any]:
        return {
            "phrase": self.phrase,
            "categories": list(self.categories),
            "method": self.method,
            "detail": self.detail,
        }


def target_vocabulary(extra: Sequence[str] = ()) -> list[str]:
    """The simulator's categories, then any other (an imported scene's own) in the given order."""
    names = list(CATEGORIES)
    return names + [c for c in dict.fromkeys(extra) if c not in CATEGORIES]


def _normalised(phrase: str) -> str:
    return " ".join(phrase.lower().split())


def resolve_target(
    phrase: str,
    vocabulary: Sequence[str],
    encoder: Callable[[], TextEncoderLike] | None = None,
    explicit: Mapping[str, Sequence[str]] | None = None,
    floor: float = TARGET_SIMILARITY_FLOOR,
    margin: float = TARGET_SIMILARITY_MARGIN,
) -> TargetMapping:
    """The categories ``phrase`` names among ``vocabulary`` (see the module docstring).

    ``encoder`` (a function returning the text encoder, such as
    :func:`~sage.common.text_encoder.shared_text_encoder`) is called only when the phrase reaches the
    embedding rule, so category names and mapped phrases load no model. Raises ``ValueError``
    for an empty phrase, an explicit mapping to unknown categories, or a phrase that names nothing.
    """
    key = _normalised(phrase)
    if not key:
        raise ValueError("a target must be a non-empty phrase")
    for written, categories in (explicit or {}).items():
        if _normalised(written) == key:
            unknown = [c for c in categories if c not in vocabulary]
            if not categories or unknown:
                raise ValueError(f"target {phrase!r} maps to unknown categories {unknown or '(none)'}")
            return TargetMapping(phrase, tuple(categories), "config", "explicit mapping")
    if key in vocabulary:
        return TargetMapping(phrase, (key,), "category", "a category name")
    words = name_words(key)
    if words and not PREPOSITIONS & set(words):
        found = head_noun(words)
        if found is not None and found.category != STRUCTURE and found.category in vocabulary:
            return TargetMapping(phrase, (found.category,), "word table", found.describe())
    if encoder is None:
        raise ValueError(f"target {phrase!r} is no category name and no encoder was given to map it")
    vectors = np.asarray(encoder().encode([key, *vocabulary]), dtype=np.float32)
    similarity = vectors[1:] @ vectors[0]
    order = np.argsort(-similarity, kind="stable")
    best = float(similarity[order[0]])
    nearest = ", ".join(f"{vocabulary[i]} {similarity[i]:.2f}" for i in order[:3])
    if best < floor:
        raise ValueError(
            f"target {phrase!r} names no category: nearest {nearest}, under {floor:.2f}; use a category "
            "name or map the phrase explicitly"
        )
    chosen = tuple(vocabulary[i] for i in order if similarity[i] >= best - margin)
    return TargetMapping(phrase, chosen, "embedding", f"nearest {nearest}; within {margin:.2f} of the best")
