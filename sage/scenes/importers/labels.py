"""Categories for imported models, from their names.

Gazebo model names are free text ("IKEA_Sofa", "bed_01", "OfficeChairBlack", "kitchen_wall_3").
A name is split into lower-case words (underscores, dashes, digits and camelCase humps all separate
words), then labelled by the first rule that applies:

1. **User overrides** (:class:`LabelOverride`): a model name or glob mapped to a category,
   ``structure`` or ``ignore`` (leave the model out, say the robot's own model).
2. **Word table** (:data:`ALIASES`, :data:`STRUCTURE_WORDS`): the longest run of words found in
   the table wins, and among runs as long the right-most (English puts the head noun last:
   "floor_lamp" is a lamp, "bedside_table" a nightstand, "kitchen_wall" structure).
3. **Text embedding**: the words against every category name in the shared text encoder's space;
   the nearest category counts if its cosine similarity reaches ``similarity_floor``.
4. Otherwise the model is **unknown**: it stays in the scene as an object of category
   :data:`UNKNOWN_CATEGORY` (rendered, an obstacle, with an instance id), because its geometry is
   real and the robot must see and avoid it; its generic category names nothing a user would ask for.

Walls, floors, ceilings, doors, windows (and stairs, columns, ground planes) are *structure*: they
become the scene's walls, not objects.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

UNKNOWN_CATEGORY = "object"
STRUCTURE = "structure"
IGNORE = "ignore"

LabelKind = Literal["object", "structure", "ignore"]
LabelMethod = Literal["override", "table", "embedding", "unknown"]

STRUCTURE_WORDS: frozenset[str] = frozenset(
    {
        "wall", "walls", "floor", "floors", "flooring", "ground", "groundplane", "ceiling", "ceilings", "roof",
        "door", "doors", "doorway", "doorframe", "window", "windows", "windowframe", "stair", "stairs",
        "staircase", "column", "pillar", "beam", "building", "baseboard", "skirting",
    }
)  # fmt: skip
"""Words that make a model (or a link inside one) structure."""

ALIASES: dict[str, str] = {
    **{w: "bed" for w in ("bed", "beds", "bunkbed", "cot", "crib")},
    **{w: "sofa" for w in ("sofa", "sofas", "couch", "settee", "loveseat", "sectional", "divan", "futon")},
    **{w: "armchair" for w in ("armchair", "recliner", "easychair", "wingchair")},
    **{w: "chair" for w in ("chair", "chairs")},
    **{w: "refrigerator" for w in ("refrigerator", "fridge", "refridgerator", "freezer", "icebox")},
    **{w: "toilet" for w in ("toilet", "wc", "watercloset", "lavatory", "loo")},
    **{w: "sink" for w in ("sink", "washbasin", "basin", "washstand")},
    **{w: "bathtub" for w in ("bathtub", "bath", "tub")},
    **{w: "shower" for w in ("shower", "showercabin", "showerstall")},
    **{w: "tv" for w in ("tv", "television", "telly", "monitor", "flatscreen")},
    **{w: "tv stand" for w in ("tvstand", "tvcabinet", "tvunit", "mediaconsole")},
    **{w: "table" for w in ("table", "tables", "diningtable")},
    **{w: "coffee table" for w in ("coffeetable", "cocktailtable")},
    **{w: "nightstand" for w in ("nightstand", "bedsidetable", "nighttable", "bedside")},
    **{w: "desk" for w in ("desk", "desks")},
    **{w: "shelf" for w in ("shelf", "shelves", "bookshelf", "bookcase", "shelving")},
    **{w: "cabinet" for w in ("cabinet", "cupboard", "sideboard", "credenza", "locker")},
    **{w: "wardrobe" for w in ("wardrobe", "closet", "armoire")},
    **{w: "dresser" for w in ("dresser", "chestofdrawers", "drawers", "commode")},
    **{w: "lamp" for w in ("lamp", "floorlamp", "tablelamp", "lantern")},
    **{
        w: "plant"
        for w in (
            "plant",
            "plants",
            "houseplant",
            "pottedplant",
            "flowerpot",
            "ficus",
            "cactus",
            "tree",
            "bush",
            "shrub",
        )
    },
    **{w: "oven" for w in ("oven", "stove", "cooker", "cooktop", "hob")},
    **{w: "microwave" for w in ("microwave",)},
    **{w: "dishwasher" for w in ("dishwasher",)},
    **{w: "washing machine" for w in ("washingmachine", "washer", "laundrymachine")},
    **{w: "counter" for w in ("counter", "countertop", "worktop", "kitchenisland")},
    **{w: "mirror" for w in ("mirror",)},
    **{w: "picture" for w in ("picture", "painting", "poster", "artwork", "photo")},
    **{w: "laptop" for w in ("laptop",)},
    **{w: "stool" for w in ("stool", "barstool", "footstool")},
    **{w: "bench" for w in ("bench",)},
    **{w: "coat rack" for w in ("coatrack", "coatstand", "hatstand", "coathanger")},
    **{
        w: "trash can"
        for w in ("trashcan", "trash", "garbage", "garbagecan", "bin", "dustbin", "wastebasket", "wastebin")
    },
}
"""Words (and runs of words written together) that name a category outright."""

MAX_RUN_WORDS = 3


class TextEncoderLike(Protocol):
    def encode(self, texts: Sequence[str]) -> np.ndarray: ...


@dataclass(frozen=True)
class LabelOverride:
    """A user's rule: model names matching ``pattern`` (a name or a glob, any case) get ``category``."""

    pattern: str
    category: str


@dataclass(frozen=True)
class Label:
    """What a model is: an object of a category, structure, or left out; how that was decided."""

    kind: LabelKind
    category: str | None
    method: LabelMethod
    matched_name: str
    similarity: float | None = None


_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])")


def name_words(name: str) -> list[str]:
    """Lower-case words of a model name: ``"IKEA_Sofa-02"`` -> ``["ikea", "sofa"]``."""
    spaced = _CAMEL.sub(" ", name)
    return [w for w in re.split(r"[^a-zA-Z]+", spaced.lower()) if w]


def table_label(words: Sequence[str]) -> str | None:
    """The category (or :data:`STRUCTURE`) the word table gives, or None (see the module docstring)."""
    for size in range(min(MAX_RUN_WORDS, len(words)), 0, -1):
        for start in range(len(words) - size, -1, -1):
            run = "".join(words[start : start + size])
            if run in STRUCTURE_WORDS:
                return STRUCTURE
            if run in ALIASES:
                return ALIASES[run]
            if size == 1 and run.endswith("s") and run[:-1] in ALIASES:
                return ALIASES[run[:-1]]
    return None


def is_structure_name(name: str) -> bool:
    """Does the word table call this name (of a model, a link or a visual) structure?"""
    return table_label(name_words(name)) == STRUCTURE


def parse_label_overrides(document: object, source: str) -> list[LabelOverride]:
    """Overrides from a parsed YAML or JSON mapping ``{name_or_glob: category}``, in file order."""
    if not isinstance(document, Mapping):
        raise ValueError(
            f"{source}: a label file maps model names or globs to categories, got {type(document).__name__}"
        )
    overrides = []
    for pattern, category in document.items():
        if not isinstance(pattern, str) or not pattern.strip():
            raise ValueError(f"{source}: every key must be a non-empty model name or glob, got {pattern!r}")
        if not isinstance(category, str) or not category.strip() or len(category) > 64:
            raise ValueError(
                f"{source}: {pattern!r} must map to a category name (1 to 64 characters), got {category!r}"
            )
        overrides.append(LabelOverride(pattern=pattern, category=category.strip()))
    return overrides


class CategoryLabeler:
    """Labels model names with the simulator's categories (see the module docstring for the rules)."""

    def __init__(
        self,
        categories: Sequence[str],
        encoder: TextEncoderLike,
        similarity_floor: float,
        overrides: Sequence[LabelOverride] = (),
    ) -> None:
        if not categories:
            raise ValueError("the labeller needs at least one category")
        if not 0.0 <= similarity_floor <= 1.0:
            raise ValueError(f"similarity_floor must lie in [0, 1], got {similarity_floor}")
        self.categories = list(categories)
        self.encoder = encoder
        self.similarity_floor = similarity_floor
        self.overrides = list(overrides)
        self._category_vectors = np.asarray(encoder.encode(self.categories), dtype=np.float32)
        self._known = set(self.categories)

    def label(self, names: Sequence[str]) -> Label:
        """Label a model by its candidate names, most specific first (instance name, model name, ...)."""
        names = [n for n in names if n.strip()]
        if not names:
            raise ValueError("a model needs at least one non-empty name to be labelled")
        for name in names:
            override = self._override(name)
            if override is not None:
                return override
        for name in names:
            found = table_label(name_words(name))
            if found == STRUCTURE:
                return Label("structure", None, "table", name)
            if found is not None:
                return Label("object", found, "table", name)
        return self._embedding(names)

    def _override(self, name: str) -> Label | None:
        lowered = name.lower()
        exact = [o for o in self.overrides if o.pattern.lower() == lowered]
        globbed = [o for o in self.overrides if fnmatch.fnmatchcase(lowered, o.pattern.lower())]
        for rule in exact + globbed:
            if rule.category == STRUCTURE:
                return Label("structure", None, "override", name)
            if rule.category == IGNORE:
                return Label("ignore", None, "override", name)
            return Label("object", rule.category, "override", name)
        return None

    def _embedding(self, names: Sequence[str]) -> Label:
        phrases = {name: " ".join(name_words(name)) for name in names}
        usable = [(name, phrase) for name, phrase in phrases.items() if phrase]
        if not usable:
            return Label("object", UNKNOWN_CATEGORY, "unknown", names[0])
        vectors = np.asarray(self.encoder.encode([p for _, p in usable]), dtype=np.float32)
        similarity = vectors @ self._category_vectors.T
        row, col = np.unravel_index(int(np.argmax(similarity)), similarity.shape)
        best = float(similarity[row, col])
        name = usable[row][0]
        if best >= self.similarity_floor:
            return Label("object", self.categories[col], "embedding", name, best)
        return Label("object", UNKNOWN_CATEGORY, "unknown", name, best)
