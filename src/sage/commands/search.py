"""``sage search PROMPT...``: search for objects one after another on a running stack, with live progress.

Output for people: a progress line (redrawn on a terminal, a new line every ``--progress-every-s``
otherwise, so logs and CI show it too) and one summary line per query. Output for scripts: ``--json``
prints one JSON object per query on its own line, and ``--follow`` adds the task's start and its
progress as JSON lines before it. Ctrl-C cancels the running search on the coordinator.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sage.common.exit_codes import ExitCode

from .options import DeprecatedAlias, add_zenoh_arguments, client_session, robot_id

if TYPE_CHECKING:
    from sage.common.schemas import SearchResult, SearchStatus


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("prompts", nargs="+", help='what to find, e.g. "bed" "toilet" "a red chair"')
    parser.add_argument(
        "--value-map-prompt",
        default=None,
        help='the value map\'s (zero-shot) prompt, e.g. "a door leading to a bed" '
        "(default: the target prompt alone)",
    )
    parser.add_argument(
        "--zero-shot", dest="value_map_prompt", action=DeprecatedAlias, replacement="--value-map-prompt"
    )
    parser.add_argument(
        "--time-limit-s", type=float, default=300.0, help="time limit per query, in sim seconds"
    )
    parser.add_argument(
        "--soft-threshold", type=float, default=0.6, help="detection score (0-1) worth a closer look"
    )
    parser.add_argument(
        "--hard-threshold", type=float, default=0.8, help="detection score (0-1) that confirms a target"
    )
    parser.add_argument(
        "--start-timeout-s",
        type=float,
        default=60.0,
        help="how long to retry starting while the stack warms up, in wall-clock seconds",
    )
    parser.add_argument("--save-images", metavar="DIR", help="write each confirmed target's image here")
    parser.add_argument("--json", action="store_true", help="one JSON object per query, each on its own line")
    parser.add_argument(
        "--follow",
        action="store_true",
        help="JSON lines of the start and the progress too, before each result (implies --json)",
    )
    parser.add_argument(
        "--progress-every-s",
        type=float,
        default=5.0,
        help="when stdout is no terminal: a progress line every this many wall-clock seconds (0: none)",
    )
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.schemas import SearchRequest
    from sage.common.transport import Transport, open_session
    from sage.search_client import SearchClient

    requests = [  # all checked before anything starts: a bad flag is a usage error, not a half-run
        SearchRequest(
            prompt=prompt,
            zero_shot_prompt=args.value_map_prompt,
            time_limit_s=args.time_limit_s,
            soft_threshold=args.soft_threshold,
            hard_threshold=args.hard_threshold,
        )
        for prompt in args.prompts
    ]
    session = open_session(client_session(args))
    try:
        client = SearchClient(Transport(session, robot_id(args)))
        as_json = args.json or args.follow
        progress = Progress(as_json, args.follow, sys.stdout.isatty(), args.progress_every_s)
        outcomes = []
        for request in requests:
            result = client.run(
                request,
                on_status=progress.status,
                on_started=functools.partial(progress.started, prompt=request.prompt),
                start_timeout_s=args.start_timeout_s,
            )
            progress.end_line()
            image_file = save_image(result, args.save_images)
            if as_json:
                emit({"event": "result", **result_json(result, image_file)})
            else:
                print(summary(result, image_file))
            outcomes.append(result.outcome)
        return exit_code(outcomes)
    finally:
        session.close()


FOUND_OUTCOMES = ("found", "found_by_other")
"""Outcomes in which the target is found: by this robot, or, in a fleet, by another (docs/concepts.md,
"Coordinated search"), which a script waiting for the target wants to hear as success too."""


def exit_code(outcomes: Sequence[str]) -> ExitCode:
    """0 when every target was found (by this robot or another of its fleet), else 1 (not found, timed
    out or cancelled by someone else)."""
    return ExitCode.OK if all(outcome in FOUND_OUTCOMES for outcome in outcomes) else ExitCode.NOT_FOUND


class Progress:
    """Where the progress of a search goes: the terminal's redrawn line, log lines, or JSON lines."""

    def __init__(self, as_json: bool, follow: bool, tty: bool, every_s: float) -> None:
        self.as_json = as_json
        self.follow = follow
        self.tty = tty and not as_json
        self.every_s = every_s
        self._last: SearchStatus | None = None
        self._printed_at = -float("inf")
        self._open_line = False

    def started(self, task_id: str, prompt: str) -> None:
        if self.as_json and self.follow:
            emit({"event": "started", "task_id": task_id, "prompt": prompt})

    def status(self, status: SearchStatus) -> None:
        if status is self._last:  # the client hands the latest again while nothing new came
            return
        self._last = status
        if self.as_json:
            if self.follow:
                emit({"event": "status", **status.model_dump(mode="json", exclude={"header"})})
            return
        from sage.search_client import progress_line

        if self.tty:
            print("\r" + progress_line(status)[:150].ljust(150), end="", flush=True)
            self._open_line = True
        elif self.every_s > 0 and time.monotonic() - self._printed_at >= self.every_s:
            print(progress_line(status), flush=True)
            self._printed_at = time.monotonic()

    def end_line(self) -> None:
        """Close the redrawn line before the summary, and start the next query's progress afresh."""
        if self._open_line:
            print()
            self._open_line = False
        self._printed_at = -float("inf")


def emit(record: dict[str, Any]) -> None:
    print(json.dumps(record), flush=True)


def save_image(result: SearchResult, folder: str | None) -> Path | None:
    if result.image is None or not folder:
        return None
    Path(folder).mkdir(parents=True, exist_ok=True)
    path = Path(folder) / f"{result.task_id}.{result.image.encoding}"
    path.write_bytes(result.image.data)
    return path


def result_json(result: SearchResult, image_file: Path | None) -> dict[str, Any]:
    """A result as JSON: everything but the picture's bytes (``image_file`` names where they went)."""
    record = result.model_dump(mode="json", exclude={"image"})
    record["found"] = result.outcome == "found"
    record["image_file"] = str(image_file) if image_file else None
    return record


def summary(result: SearchResult, image_file: Path | None) -> str:
    x, y, _ = result.final_pose.position
    line = (
        f"{result.prompt!r}: {result.outcome} ({result.reason}); stopped at ({x:.2f}, {y:.2f}) after "
        f"{result.path_length_m:.1f} m and {result.elapsed_s:.0f} s"
    )
    return line + (f"\n  evidence image: {image_file}" if image_file else "")
