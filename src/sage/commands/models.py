"""``sage models list|check|yoloe-prompts``: the real backends' models, before any service starts.

``list`` says what each real backend needs, where it looks and whether it is there; ``check`` exits
with code 5 (``ExitCode.MISSING_MODEL``) and one line per missing item, with the command that gets it
on a machine with internet, so that a supervisor (compose's gpu profile) stops before starting a
service that would only fail; ``yoloe-prompts`` writes the detector's prompt-embedding file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sage.common.exit_codes import ExitCode


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``list``, ``check`` and ``yoloe-prompts`` under ``sage models``."""
    for name, help_text, func in (
        ("list", "what each real backend needs, where it looks, and whether it is there", _list),
        ("check", "exit 5 with one line per missing model (what to run to get it)", _check),
    ):
        action = subparsers.add_parser(name, help=help_text, description=help_text)
        action.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="SERVICE.KEY=VALUE",
            help="override a service's config field, e.g. scorer.blip2.model_path=/models/blip2 "
            "(the SAGE_<SERVICE>__... environment applies too, as for `sage run`)",
        )
        action.add_argument(
            "--configured",
            action="store_true",
            help="only the backends the services' configs select (default: all three real backends)",
        )
        action.add_argument("--json", action="store_true", help="print a JSON list, one object per item")
        action.set_defaults(func=func)

    prompts = subparsers.add_parser(
        "yoloe-prompts",
        help="write the detector's prompt-embedding file (.npz) from a local YOLO-E checkpoint and text model",
        description="Embed prompts with YOLO-E's own text path (MobileCLIP text tower, then the checkpoint's "
        "prompt head) and write the file detector.yoloe.text_embeddings_path reads.",
    )
    prompts.add_argument(
        "prompts", nargs="+", metavar="PROMPT", help="prompts to embed, e.g. bed 'a red chair'"
    )
    prompts.add_argument("--weights", type=Path, required=True, help="YOLO-E segmentation checkpoint (.pt)")
    prompts.add_argument(
        "--text-model", type=Path, required=True, help="MobileCLIP TorchScript text model (mobileclip_blt.ts)"
    )
    prompts.add_argument("--out", type=Path, required=True, help="the .npz file to write")
    prompts.set_defaults(func=_yoloe_prompts)


def _items(args: argparse.Namespace) -> list:
    from sage.models import model_items, service_configs

    items = model_items(service_configs(args.set))
    return [i for i in items if i.configured] if args.configured else items


def _list(args: argparse.Namespace) -> int:
    items = _items(args)
    if args.json:
        print(json.dumps([i.as_dict() for i in items], indent=2))
        return ExitCode.OK
    for i in items:
        state = "found  " if i.found else "MISSING"
        print(f"{state} {i.service} {i.backend}: {i.item}")
        print(f"        looks in {i.looks_in} ({i.config_key}); {i.detail}")
        if not i.found:
            print(f"        get it: {i.get}")
    return ExitCode.OK


def _check(args: argparse.Namespace) -> int:
    items = _items(args)
    missing = [i for i in items if not i.found]
    if args.json:
        print(json.dumps([i.as_dict() for i in missing], indent=2))
    for i in missing:
        print(
            f"sage: missing model: {i.service} {i.backend}: {i.item} ({i.looks_in}); get it: {i.get}",
            file=sys.stderr,
        )
    if missing:
        return ExitCode.MISSING_MODEL
    if not args.json:
        print(f"all {len(items)} model items found")
    return ExitCode.OK


def _yoloe_prompts(args: argparse.Namespace) -> int:
    from sage.models import write_yoloe_prompts

    path = write_yoloe_prompts(args.weights, args.text_model, args.prompts, args.out)
    print(f"wrote {len(set(args.prompts))} prompt embeddings to {path}")
    return ExitCode.OK
