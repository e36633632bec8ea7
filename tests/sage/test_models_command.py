"""``sage models list|check|yoloe-prompts``: what the real backends need, found or missing, on this machine.

The Hugging Face cache is pointed at a temporary folder, so the tests see exactly the models they put
there: a cache entry laid out as ``hf download`` leaves it, a save_pretrained folder, checkpoint files.
"""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest

from sage.cli import main
from sage.common.exit_codes import ExitCode


@pytest.fixture(autouse=True)
def empty_hf_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "hf-cache"
    cache.mkdir()
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_CACHE", str(cache))
    for name in ("SCORER", "DETECTOR", "MEMORY"):
        for key in list(os.environ):
            if key.startswith(f"SAGE_{name}__"):
                monkeypatch.delenv(key)
    return cache


def _listed(capsys: pytest.CaptureFixture[str], *args: str) -> list[dict]:
    assert main(["models", "list", "--json", *args]) == ExitCode.OK
    return json.loads(capsys.readouterr().out)


def test_list_names_the_three_real_backends_and_what_each_needs(capsys: pytest.CaptureFixture[str]) -> None:
    items = _listed(capsys)
    assert {(i["service"], i["backend"]) for i in items} == {
        ("scorer", "blip2"),
        ("detector", "yoloe"),
        ("memory", "fastsam_clip"),
    }
    assert len(items) == 5 and not any(i["found"] for i in items)
    assert not any(i["configured"] for i in items)  # the defaults run the sim backends
    blip2 = next(i for i in items if i["backend"] == "blip2")
    assert blip2["looks_in"] == "Hugging Face cache entry Salesforce/blip2-itm-vit-g"
    assert "`hf download Salesforce/blip2-itm-vit-g`" in blip2["get"]


def test_found_models_are_reported_with_their_shapes(
    tmp_path: Path, empty_hf_cache: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    snapshot = (
        empty_hf_cache
        / "models--openai--clip-vit-base-patch32"
        / "snapshots"
        / "3d74acf9a28c67741b2f4f2ea7635f0aaf6f0268"
    )
    snapshot.mkdir(parents=True)
    vision = {"hidden_size": 768, "num_hidden_layers": 12, "image_size": 224, "patch_size": 32}
    (snapshot / "config.json").write_text(
        json.dumps({"model_type": "clip", "vision_config": vision, "projection_dim": 512})
    )
    fastsam = tmp_path / "FastSAM-s.pt"
    fastsam.write_bytes(b"\0" * 2_000_000)
    prompts = tmp_path / "prompts.npz"
    np.savez(
        prompts,
        embeddings=np.zeros((1, 2, 512), np.float32),
        names=np.array(["bed", "chair"]),
        model="yoloe-11s",
    )
    items = _listed(
        capsys,
        "--set", f"memory.fastsam_clip.segmenter_path={fastsam}",
        "--set", f"detector.yoloe.text_embeddings_path={prompts}",
    )  # fmt: skip
    memory = {i["item"].split()[0]: i for i in items if i["service"] == "memory"}
    assert memory["FastSAM"]["found"] and memory["FastSAM"]["detail"] == "2.0 MB"
    clip = memory["CLIP-family"]
    assert (
        clip["found"]
        and clip["detail"] == "clip, vision 768-d x 12 layers at 224 px / patch 32, projection_dim 512"
    )
    embeddings = next(i for i in items if i["item"] == "YOLO-E prompt embeddings")
    assert embeddings["found"] and "2 prompts for checkpoint yoloe-11s" in embeddings["detail"]


def test_check_fails_with_one_line_per_missing_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["models", "check"]) == ExitCode.MISSING_MODEL
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 5 and all(line.startswith("sage: missing model: ") for line in lines)
    assert sum("hf download" in line for line in lines) == 2  # BLIP-2 and CLIP
    assert sum("FastSAM-s.pt" in line or "yoloe-11s-seg.pt" in line for line in lines) == 3


def test_check_configured_checks_only_the_backends_the_services_select(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["models", "check", "--configured"]) == ExitCode.OK  # sim everywhere: nothing needed
    assert capsys.readouterr().out.strip() == "all 0 model items found"
    monkeypatch.setenv("SAGE_SCORER__BACKEND", "blip2")  # as compose's gpu profile configures it
    monkeypatch.setenv("SAGE_SCORER__BLIP2__MODEL_PATH", str(tmp_path / "blip2-itm-vit-g"))
    assert main(["models", "check", "--configured"]) == ExitCode.MISSING_MODEL
    (line,) = capsys.readouterr().err.splitlines()
    assert "blip2-itm-vit-g" in line and "--local-dir blip2-itm-vit-g" in line


def test_yoloe_prompts_refuses_missing_inputs_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    weights, text_model = tmp_path / "yoloe-11s-seg.pt", tmp_path / "mobileclip_blt.ts"
    args = ["models", "yoloe-prompts", "bed", "--weights", str(weights), "--text-model", str(text_model)]
    args += ["--out", str(tmp_path / "prompts.npz")]
    assert main(args) == ExitCode.MISSING_MODEL
    assert "YOLO-E checkpoint" in capsys.readouterr().err
    weights.write_bytes(b"checkpoint")
    assert main(args) == ExitCode.MISSING_MODEL
    assert "MobileCLIP text model" in capsys.readouterr().err
    text_model.write_bytes(b"torchscript")
    code = main(args)
    err = capsys.readouterr().err
    if importlib.util.find_spec("clip") is None:
        assert code == ExitCode.MISSING_MODEL and "ultralytics/CLIP" in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
