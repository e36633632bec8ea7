"""Categories for imported models, from their names.

Gazebo model names are free text ("IKEA_Sofa", "bed_01", "OfficeChairBlack", "kitchen_wall_3",
"DeskPortraitFrame"). A name is split into lower-case words (underscores, dashes, digits and
camelCase humps all separate words), then labelled by the first rule that applies:

1. **User overrides** (:class:`LabelOverride`): a model name or glob mapped to a category,
   ``structure`` or ``ignore`` (leave the model out, say the robot's own model).
2. **Word table** (:data:`ALIASES`, :data:`STRUCTURE_WORDS`): the **head noun decides**. English
   compounds put the head last and its modifiers before it, so the right-most word (or run of up
   to three words written together, the longest first) found in the table names the category and
   the words before it only say which kind: "DeskPortrait" is a picture, "floor_lamp" a lamp,
   "bedside_table" a nightstand (the run "bedsidetable"), "ShoeRack" a shoe rack, "WineRack" a rack
   (of wine), "kitchen_wall" structure, "OfficeChairBlack" a chair (a colour is no table word).
3. **Text embedding**: the words against every category name in the shared text encoder's space;
   the nearest category counts if its cosine similarity reaches ``similarity_floor`` **and** beats
   the second-nearest by ``similarity_margin`` (a name halfway between two categories names neither).
4. Otherwise the model is **unknown**: it stays in the scene as an object of category
   :data:`UNKNOWN_CATEGORY` (rendered, an obstacle, with an instance id), because its geometry is
   real and the robot must see and avoid it; its generic category names nothing a user would ask for.

Every :class:`Label` carries ``reason``, one line saying how it was decided, for the import report.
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
    **{w: "bed" for w in ("bed", "beds", "bunkbed", "cot", "crib", "bedframe", "mattress")},
    **{w: "sofa" for w in ("sofa", "sofas", "couch", "settee", "loveseat", "sectional", "divan", "futon")},
    **{w: "armchair" for w in ("armchair", "recliner", "easychair", "wingchair")},
    **{w: "chair" for w in ("chair", "chairs")},
    **{w: "refrigerator" for w in ("refrigerator", "fridge", "refridgerator", "freezer", "icebox")},
    **{w: "toilet" for w in ("toilet", "wc", "watercloset", "lavatory", "loo")},
    **{w: "sink" for w in ("sink", "washbasin", "basin", "washstand")},
    **{w: "bathtub" for w in ("bathtub", "bath", "tub")},
    **{w: "shower" for w in ("shower", "showercabin", "showerstall")},
    **{w: "tv" for w in ("tv", "television", "telly", "monitor", "flatscreen")},
    **{w: "tv stand" for w in ("tvstand", "tvcabinet", "tvunit", "tvbench", "mediaconsole")},
    **{w: "table" for w in ("table", "tables", "diningtable")},
    **{w: "coffee table" for w in ("coffeetable", "cocktailtable")},
    **{w: "nightstand" for w in ("nightstand", "bedsidetable", "nighttable", "bedside")},
    **{w: "desk" for w in ("desk", "desks")},
    **{
        w: "shelf"
        for w in ("shelf", "shelves", "bookshelf", "bookshelves", "bookcase", "shelving", "wallshelf")
    },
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
    **{w: "microwave" for w in ("microwave", "microwaveoven")},
    **{w: "dishwasher" for w in ("dishwasher",)},
    **{w: "washing machine" for w in ("washingmachine", "washer", "laundrymachine")},
    **{
        w: "counter"
        for w in (
            "counter",
            "countertop",
            "worktop",
            "kitchenisland",
            "cookingbench",
            "kitchenbench",
            "benchtop",
        )
    },
    **{w: "mirror" for w in ("mirror",)},
    **{
        w: "picture"
        for w in (
            "picture",
            "painting",
            "poster",
            "artwork",
            "photo",
            "photograph",
            "portrait",
            "frame",
            "photoframe",
            "pictureframe",
            "canvas",
            "wallart",
        )
    },
    **{w: "rug" for w in ("rug", "carpet", "mat", "doormat", "bathmat", "floormat", "runnerrug")},
    **{w: "curtain" for w in ("curtain", "drape", "drapes", "blind", "blinds", "curtainrod")},
    **{
        w: "ceiling light" for w in ("ceilinglight", "ceilinglamp", "chandelier", "pendantlight", "downlight")
    },
    **{w: "lamp" for w in ("light", "walllight", "walllamp", "desklamp", "readinglamp")},
    **{w: "shoe rack" for w in ("shoerack", "shoeshelf", "shoestand")},
    **{w: "rack" for w in ("rack",)},
    **{
        w: "tableware"
        for w in (
            "tableware",
            "dish",
            "dishes",
            "plate",
            "bowl",
            "cup",
            "mug",
            "cutlery",
            "dinnerware",
            "crockery",
        )
    },
    **{w: "vase" for w in ("vase",)},
    **{w: "clock" for w in ("clock", "wallclock", "alarmclock")},
    **{w: "cushion" for w in ("cushion", "pillow")},
    **{w: "book" for w in ("book", "books", "magazine")},
    **{w: "kettle" for w in ("kettle",)},
    **{w: "toaster" for w in ("toaster",)},
    **{w: "coffee maker" for w in ("coffeemaker", "coffeemachine", "espressomachine")},
    **{w: "fan" for w in ("fan", "standingfan", "floorfan", "pedestalfan")},
    **{w: "radiator" for w in ("radiator", "heater")},
    **{w: "air conditioner" for w in ("airconditioner", "aircon", "airconditioning")},
    **{w: "laptop" for w in ("laptop",)},
    **{w: "stool" for w in ("stool", "barstool", "footstool", "ottoman", "pouf", "footrest")},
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
    reason: str = ""
    """One line for the import report: the rule, the words or the similarities that decided."""


@dataclass(frozen=True)
class HeadNoun:
    """The word table's reading of a compound name: the head run, what it names, its modifiers."""

    category: str
    head: tuple[str, ...]
    modifiers: tuple[str, ...]

    def describe(self) -> str:
        head = " ".join(self.head)
        kind = f" (modifiers: {' '.join(self.modifiers)})" if self.modifiers else ""
        return f"head noun {head!r}{kind} -> {self.category}"


_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])")


def name_words(name: str) -> list[str]:
    """Lower-case words of a model name: ``"IKEA_Sofa-02"`` -> ``["ikea", "sofa"]``."""
    spaced = _CAMEL.sub(" ", name)
    return [w for w in re.split(r"[^a-zA-Z]+", spaced.lower()) if w]


def _table_entry(run: str, single_word: bool) -> str | None:
    if run in STRUCTURE_WORDS:
        return STRUCTURE
    if run in ALIASES:
        return ALIASES[run]
    if single_word and run.endswith("s") and run[:-1] in ALIASES:
        return ALIASES[run[:-1]]
    return None


def head_noun(words: Sequence[str]) -> HeadNoun | None:
    """The right-most run of words (the longest ending there first) the table knows, or None."""
    for end in range(len(words), 0, -1):
        for size in range(min(MAX_RUN_WORDS, end), 0, -1):
            start = end - size
            found = _table_entry("".join(words[start:end]), size == 1)
            if found is not None:
                return HeadNoun(found, tuple(words[start:end]), tuple(words[:start]))
    return None


def table_label(words: Sequence[str]) -> str | None:
    """The category (or :data:`STRUCTURE`) the word table gives, or None (see the module docstring)."""
    found = head_noun(words)
    return None if found is None else found.category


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
        similarity_margin: float = 0.05,
    ) -> None:
        if not categories:
            raise ValueError("the labeller needs at least one category")
        if not 0.0 <= similarity_floor <= 1.0:
            raise ValueError(f"similarity_floor must lie in [0, 1], got {similarity_floor}")
        if not 0.0 <= similarity_margin <= 1.0:
            raise ValueError(f"similarity_margin must lie in [0, 1], got {similarity_margin}")
        self.categories = list(categories)
        self.encoder = encoder
        self.similarity_floor = similarity_floor
        self.similarity_margin = similarity_margin
        self.overrides = list(overrides)
        self._category_vectors = np.asarray(encoder.encode(self.categories), dtype=np.float32)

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
            found = head_noun(name_words(name))
            if found is None:
                continue
            reason = f"word table: {found.describe()} in {name!r}"
            if found.category == STRUCTURE:
                return Label("structure", None, "table", name, reason=reason)
            return Label("object", found.category, "table", name, reason=reason)
        return self._embedding(names)

    def _override(self, name: str) -> Label | None:
        lowered = name.lower()
        exact = [o for o in self.overrides if o.pattern.lower() == lowered]
        globbed = [o for o in self.overrides if fnmatch.fnmatchcase(lowered, o.pattern.lower())]
        for rule in exact + globbed:
            reason = f"label file: {rule.pattern!r} -> {rule.category}"
            if rule.category == STRUCTURE:
                return Label("structure", None, "override", name, reason=reason)
            if rule.category == IGNORE:
                return Label("ignore", None, "override", name, reason=reason)
            return Label("object", rule.category, "override", name, reason=reason)
        return None

    def _embedding(self, names: Sequence[str]) -> Label:
        phrases = {name: " ".join(name_words(name)) for name in names}
        usable = [(name, phrase) for name, phrase in phrases.items() if phrase]
        if not usable:
            return Label("object", UNKNOWN_CATEGORY, "unknown", names[0], reason="no words in the names")
        vectors = np.asarray(self.encoder.encode([p for _, p in usable]), dtype=np.float32)
        similarity = vectors @ self._category_vectors.T
        row, col = np.unravel_index(int(np.argmax(similarity)), similarity.shape)
        best = float(similarity[row, col])
        others = similarity[row].copy()
        others[col] = -np.inf
        runner_up = int(np.argmax(others))
        second = float(others[runner_up]) if len(self.categories) > 1 else -1.0
        name, phrase = usable[row]
        scores = (
            f"{phrase!r} nearest {self.categories[col]} {best:.2f}, "
            f"next {self.categories[runner_up]} {second:.2f}"
        )
        if best < self.similarity_floor:
            reason = f"no table word; embedding {scores}: below the floor {self.similarity_floor:.2f}"
            return Label("object", UNKNOWN_CATEGORY, "unknown", name, best, reason)
        if best - second < self.similarity_margin:
            reason = (
                f"no table word; embedding {scores}: margin {best - second:.2f} under "
                f"{self.similarity_margin:.2f}, ambiguous"
            )
            return Label("object", UNKNOWN_CATEGORY, "unknown", name, best, reason)
        reason = f"embedding {scores} (margin {best - second:.2f})"
        return Label("object", self.categories[col], "embedding", name, best, reason)
