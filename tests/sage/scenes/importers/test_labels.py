"""Labels from model names: word table, structure, user overrides, text embeddings."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sage.scenes.categories import CATEGORIES
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.labels import (
    UNKNOWN_CATEGORY,
    CategoryLabeler,
    is_structure_name,
    name_words,
    parse_label_overrides,
    table_label,
)
from sage.scenes.importers.pipelines import import_sdf

from .conftest import FakeEncoder


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("IKEA_Sofa", ["ikea", "sofa"]),
        ("bed_01", ["bed"]),
        ("OfficeChairBlack", ["office", "chair", "black"]),
        ("TV-stand.002", ["tv", "stand"]),
        ("XMLParser9", ["xml", "parser"]),
        ("__42__", []),
    ],
)
def test_name_words(name: str, words: list[str]) -> None:
    assert name_words(name) == words


@pytest.mark.parametrize(
    ("name", "category"),
    [
        ("bed_01", "bed"),
        ("IKEA_Sofa", "sofa"),
        ("toilet", "toilet"),
        ("fridge", "refrigerator"),
        ("OfficeChairBlack", "chair"),
        ("floor_lamp", "lamp"),  # the head noun (last) wins over "floor"
        ("bedside_table", "nightstand"),  # a two-word run beats one word
        ("coffee_table_2", "coffee table"),
        ("tv_stand", "tv stand"),
        ("KitchenCabinets", "cabinet"),  # plural
        ("kitchen_wall_3", "structure"),
        ("ground_plane", "structure"),
        ("Door_12", "structure"),
        ("window", "structure"),
        ("unit_box", None),
    ],
)
def test_word_table(name: str, category: str | None) -> None:
    assert table_label(name_words(name)) == category


@pytest.mark.parametrize(
    ("name", "category", "reason"),
    [
        # a picture whatever furniture word precedes it (these became desks)
        ("DeskPortrait_03", "picture", "head noun 'portrait' (modifiers: desk) -> picture"),
        ("Desk_Photo_Frame", "picture", "head noun 'photo frame' (modifiers: desk) -> picture"),
        ("TablePictureFrame", "picture", "head noun 'picture frame' (modifiers: table) -> picture"),
        # a rack of what precedes it
        ("ShoeRack_01", "shoe rack", "head noun 'shoe rack' -> shoe rack"),
        ("WineRack", "rack", "head noun 'rack' (modifiers: wine) -> rack"),
        ("CoatRackOak", "coat rack", "head noun 'coat rack' -> coat rack"),
        # a cooking bench is a kitchen counter, tableware is not a table
        ("CookingBench", "counter", "head noun 'cooking bench' -> counter"),
        ("Tableware_Set", "tableware", "head noun 'tableware' -> tableware"),
        # the head noun beats a structure word before it
        ("WindowCurtain", "curtain", "head noun 'curtain' (modifiers: window) -> curtain"),
        ("FloorCarpet_2", "rug", "head noun 'carpet' (modifiers: floor) -> rug"),
        ("CeilingLamp", "ceiling light", "head noun 'ceiling lamp' -> ceiling light"),
        ("bed_frame", "bed", "head noun 'bed frame' -> bed"),
        ("microwave_oven", "microwave", "head noun 'microwave oven' -> microwave"),
        ("kitchen_wall_3", "structure", "head noun 'wall' (modifiers: kitchen) -> structure"),
    ],
)
def test_compound_names_take_their_head_noun(
    labeler: CategoryLabeler, name: str, category: str, reason: str
) -> None:
    label = labeler.label([name])
    assert (label.category or label.kind) == category
    assert label.method == "table"
    assert label.reason == f"word table: {reason} in {name!r}"


def test_an_embedding_needs_a_margin_over_the_second_category() -> None:
    class TwoNear(FakeEncoder):
        """'lounger' at 0.70 to armchair and 0.68 to sofa; 'settee' at 0.75 and 0.40."""

        def _vector(self, text: str) -> np.ndarray:
            pairs = {"lounger": (0.70, 0.68), "recamier": (0.75, 0.40)}
            if text not in pairs:
                return super()._vector(text)
            v = np.zeros(384, dtype=np.float32)
            a, s = pairs[text]
            v[self.axis["armchair"]], v[self.axis["sofa"]] = a, s
            v[383] = np.sqrt(1.0 - a * a - s * s)
            return v

    labeler = CategoryLabeler(list(CATEGORIES), TwoNear(list(CATEGORIES)), 0.6, similarity_margin=0.05)
    ambiguous = labeler.label(["lounger"])
    assert (ambiguous.category, ambiguous.method) == (UNKNOWN_CATEGORY, "unknown")
    assert ambiguous.reason == (
        "no table word; embedding 'lounger' nearest armchair 0.70, next sofa 0.68: margin 0.02 under 0.05, "
        "ambiguous"
    )
    clear = labeler.label(["recamier"])
    assert (clear.category, clear.method) == ("armchair", "embedding")
    assert clear.reason == "embedding 'recamier' nearest armchair 0.75, next sofa 0.40 (margin 0.35)"


def test_structure_names() -> None:
    assert (
        is_structure_name("Wall_0")
        and is_structure_name("CeilingTiles")
        and not is_structure_name("wall_cabinet")
    )


def test_labels_from_names_first_candidate_first(labeler: CategoryLabeler) -> None:
    label = labeler.label(["IKEA_Sofa", "model_0042"])
    assert (label.kind, label.category, label.method, label.matched_name) == (
        "object",
        "sofa",
        "table",
        "IKEA_Sofa",
    )
    # an instance name that says nothing falls back to the model (URI) name
    label = labeler.label(["item_7", "fridge"])
    assert (label.category, label.matched_name) == ("refrigerator", "fridge")
    assert labeler.label(["house_wall"]).kind == "structure"


def test_labels_from_embeddings_above_the_floor(labeler: CategoryLabeler) -> None:
    # the fake encoder puts "chesterfield" at similarity 0.8 to "sofa" and "gizmo" at 0.3 to "lamp" (floor 0.6)
    label = labeler.label(["Chesterfield_3"])
    assert (label.kind, label.category, label.method) == ("object", "sofa", "embedding")
    assert label.similarity == pytest.approx(0.8, abs=1e-6)
    unknown = labeler.label(["gizmo"])
    assert (unknown.kind, unknown.category, unknown.method) == ("object", UNKNOWN_CATEGORY, "unknown")
    assert unknown.similarity == pytest.approx(0.3, abs=1e-6)
    assert labeler.label(["___"]).category == UNKNOWN_CATEGORY


def test_user_overrides_exact_names_before_globs() -> None:
    overrides = parse_label_overrides(
        {
            "turtlebot*": "ignore",
            "Crate_*": "cabinet",
            "crate_special": "shelf",
            "big_wall_art": "picture",
            "hut": "structure",
        },
        "labels.yaml",
    )
    labeler = CategoryLabeler(list(CATEGORIES), FakeEncoder(list(CATEGORIES)), 0.6, overrides)
    assert labeler.label(["turtlebot3_burger"]).kind == "ignore"
    assert labeler.label(["crate_7"]).category == "cabinet"
    assert labeler.label(["CRATE_SPECIAL"]).category == "shelf"
    # an override beats the word table ("wall" would make it structure)
    assert labeler.label(["big_wall_art"]).category == "picture"
    assert labeler.label(["hut"]).kind == "structure"
    assert labeler.label(["crate_7"]).method == "override"


@pytest.mark.parametrize(
    ("document", "message"),
    [
        (["bed"], "maps model names or globs"),
        ({"": "bed"}, "non-empty model name"),
        ({"x": 3}, "must map to a category name"),
    ],
)
def test_bad_label_files_are_rejected(document: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_label_overrides(document, "labels.json")


def test_labeler_checks_its_arguments() -> None:
    with pytest.raises(ValueError, match="similarity_floor"):
        CategoryLabeler(["bed"], FakeEncoder(["bed"]), 1.5)
    with pytest.raises(ValueError, match="at least one category"):
        CategoryLabeler([], FakeEncoder([]), 0.5)


@pytest.mark.slow
def test_real_text_encoder_labels_names_the_table_does_not_know() -> None:
    from sage.common.text_encoder import shared_text_encoder

    labeler = CategoryLabeler(list(CATEGORIES), shared_text_encoder(), ImportConfig().similarity_floor)
    sofabed = labeler.label(["sofabed"])
    assert (sofabed.category, sofabed.method) == ("sofa", "embedding") and sofabed.similarity is not None
    assert sofabed.reason == "embedding 'sofabed' nearest sofa 0.90, next armchair 0.57 (margin 0.33)"
    assert labeler.label(["jersey_barrier"]).category == UNKNOWN_CATEGORY
    assert labeler.label(["unit_box"]).category == UNKNOWN_CATEGORY


def test_the_import_report_says_how_every_label_was_decided(
    tmp_path: Path, world_writer: Callable[..., Path], labeler: CategoryLabeler
) -> None:
    def box_model(name: str, x: float, size: str) -> str:
        return (
            f'<model name="{name}"><static>true</static><pose>{x} 0 0 0 0 0</pose><link name="l">'
            f'<visual name="v"><geometry><box><size>{size}</size></box></geometry></visual></link></model>'
        )

    world = world_writer(
        tmp_path / "w.world",
        box_model("DeskPortrait_2", 0.0, "0.2 0.02 0.25")
        + box_model("ShoeRack", 1.0, "0.8 0.3 0.5")
        + box_model("Chesterfield", 3.0, "2 0.9 0.8")
        + box_model("Gizmo", 5.0, "0.3 0.3 0.3")
        + box_model("KitchenWall", 7.0, "0.1 3 2.5"),
    )
    report = import_sdf(world, [], ImportConfig(), labeler).report
    reasons = {
        entry.element.rsplit("[", 1)[-1].rstrip("]"): (entry.kind, entry.category, entry.reason)
        for entry in report.labels
    }
    assert reasons == {
        "DeskPortrait_2": (
            "object",
            "picture",
            "word table: head noun 'portrait' (modifiers: desk) -> picture in 'DeskPortrait_2'",
        ),
        "ShoeRack": ("object", "shoe rack", "word table: head noun 'shoe rack' -> shoe rack in 'ShoeRack'"),
        "Chesterfield": (
            "object",
            "sofa",
            "embedding 'chesterfield' nearest sofa 0.80, next bed 0.00 (margin 0.80)",
        ),
        "Gizmo": (
            "object",
            UNKNOWN_CATEGORY,
            "no table word; embedding 'gizmo' nearest lamp 0.30, next bed 0.00: below the floor 0.60",
        ),
        "KitchenWall": (
            "structure",
            None,
            "word table: head noun 'wall' (modifiers: kitchen) -> structure in 'KitchenWall'",
        ),
    }
    by_name = {o.name.rsplit("[", 1)[-1].rstrip("]"): o for o in report.objects}
    assert by_name["DeskPortrait_2"].label_reason == reasons["DeskPortrait_2"][2]
