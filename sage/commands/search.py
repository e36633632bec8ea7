"""``sage search PROMPT...``: search for objects one after another on a running stack, with live progress."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import add_zenoh_arguments, client_session, robot_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("prompts", nargs="+", help='what to find, e.g. "bed" "toilet" "a red chair"')
    parser.add_argument("--zero-shot", default=None, help='value-map prompt, e.g. "a door leading to a bed"')
    parser.add_argument("--time-limit-s", type=float, default=300.0)
    parser.add_argument("--soft-threshold", type=float, default=0.6)
    parser.add_argument("--hard-threshold", type=float, default=0.8)
    parser.add_argument("--save-images", metavar="DIR", help="write each confirmed target's image here")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.schemas import SearchRequest, SearchStatus
    from sage.common.transport import Transport, open_session
    from sage.search_client import SearchClient, progress_line

    session = open_session(client_session(args))
    try:
        client = SearchClient(Transport(session, robot_id(args)))
        tty = sys.stdout.isatty()
        failures = 0
        for prompt in args.prompts:
            request = SearchRequest(
                prompt=prompt,
                zero_shot_prompt=args.zero_shot,
                time_limit_s=args.time_limit_s,
                soft_threshold=args.soft_threshold,
                hard_threshold=args.hard_threshold,
            )

            def show(status: SearchStatus, tty: bool = tty) -> None:
                if tty:
                    print("\r" + progress_line(status)[:150].ljust(150), end="", flush=True)

            result = client.run(request, on_status=show)
            if tty:
                print()
            x, y, _ = result.final_pose.position
            print(
                f"{prompt!r}: {result.outcome} ({result.reason}); stopped at ({x:.2f}, {y:.2f}) after "
                f"{result.path_length_m:.1f} m and {result.elapsed_s:.0f} s"
            )
            if result.image is not None and args.save_images:
                Path(args.save_images).mkdir(parents=True, exist_ok=True)
                image_path = Path(args.save_images) / f"{result.task_id}.{result.image.encoding}"
                image_path.write_bytes(result.image.data)
                print(f"  evidence image: {image_path}")
            failures += result.outcome != "found"
        return 0 if failures == 0 else 1
    finally:
        session.close()
