"""``sage eval``: run experiments, write their reports, list the named configs.

Mounted by the top-level CLI as ``sage eval ...``: :func:`add_commands` registers ``run``, ``report``
and ``list``; :func:`make_run_default` additionally lets ``sage eval --config smoke`` mean
``sage eval run --config smoke``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

DEFAULT_RUNS_DIR = Path("runs") / "eval"


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default="smoke", help="named config (sage eval list) or a YAML path")
    parser.add_argument(
        "--out", default=None, help="run directory (default runs/eval/NAME); resumed if present"
    )
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: the config's)")
    parser.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="override a top-level config field, e.g. num_scenes=3 (repeatable)",
    )
    parser.add_argument(
        "--max-episodes", type=int, default=None, help="stop after this many pending episodes (resumable)"
    )
    parser.add_argument("--report", action="store_true", help="write report.md afterwards")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print a JSON summary (NaN as null)")


def add_commands(subparsers: Any) -> None:
    """Register ``run``, ``report`` and ``list`` on an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "run",
        help="run (or resume) an experiment",
        description="Run the episodes of an experiment in parallel workers; results go to RUN/results.jsonl, "
        "one line per query, and an interrupted run resumes where it stopped. Results come from the "
        "simulator's sensor models.",
    )
    _run_arguments(p)
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser(
        "report",
        help="write a run's Markdown report with tables and plots",
        description="Tables (SR, SPL with IQR, failure modes, confusion matrices, latency) and plots for RUN.",
    )
    p.add_argument("run", help="run directory (holds run.json and results.jsonl)")
    p.add_argument("--out", default=None, help="report folder (default: RUN)")
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser(
        "parity",
        help="the same queries in the synchronous runner and as processes over Zenoh, side by side",
        description="Run one home's queries in the synchronous runner (as the evaluation does), then as "
        "separate processes over Zenoh (as a robot runs), and print each query's outcome, path length and "
        "SPL in both modes. Use it to check that a distributed deployment behaves like the evaluated one. "
        "Results come from the simulator's sensor models.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--scene-seed", type=int, default=1, help="seed of the generated home")
    p.add_argument("--seed", type=int, default=0, help="seed of the start pose and sensor noise")
    p.add_argument(
        "--targets",
        nargs="+",
        default=None,
        help="categories or phrases to search; none: the demo's choice of --num-queries targets",
    )
    p.add_argument("--num-queries", type=int, default=3, help="how many targets when --targets is not given")
    p.add_argument("--time-limit-s", type=float, default=300.0, help="sim-time limit of each query")
    p.add_argument(
        "--time-scale", type=float, default=2.0, help="sim seconds per wall second in process mode"
    )
    p.add_argument("--out", default=None, help="folder for the process run's logs; none: runs/parity-TIME")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(func=cmd_parity)

    p = subparsers.add_parser("list", help="list the named experiment configs")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_list)


def cmd_parity(args: argparse.Namespace) -> int:
    """``sage eval parity``: exit 0 when both modes found the same targets, 1 when they did not."""
    from sage.evaluation.parity import run_parity

    out = Path(args.out) if args.out else Path("runs") / time.strftime("parity-%Y%m%d-%H%M%S")
    quiet = args.json
    report = run_parity(
        out,
        scene_seed=args.scene_seed,
        targets=args.targets,
        num_queries=args.num_queries,
        time_limit_s=args.time_limit_s,
        seed=args.seed,
        time_scale=args.time_scale,
        print_fn=(lambda _line: None) if quiet else print,
    )
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        print(report.table())
    return 0 if report.same_targets_found else 1


def make_run_default(parser: argparse.ArgumentParser, subparsers: Any) -> None:
    """Let ``sage eval [run options]`` without a sub-command mean ``sage eval run [run options]``.

    ``parser`` is the one ``subparsers`` belongs to. Options given before a sub-command's name are
    overridden by that sub-command's defaults, so put them after it (or leave the sub-command out).
    """
    _run_arguments(parser)
    subparsers.required = False
    parser.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    from .config import load_eval_config
    from .harness import run_evaluation
    from .metrics import component_time, group_by_arm, stage_latency, summarize_arm
    from .results import ResultStore, finite_json

    config = load_eval_config(args.config, args.set)
    out = Path(args.out) if args.out else DEFAULT_RUNS_DIR / config.name
    session = run_evaluation(
        config, out, workers=args.workers, progress=not args.no_progress, max_episodes=args.max_episodes
    )
    records = ResultStore(out).load()
    if args.report:
        from .report import write_report

        write_report(out)
    if args.json:
        latency = stage_latency(records)
        summary = {
            "run": str(out),
            "config": config.name,
            "session": session.to_json(),
            "time_per_component_s": component_time(latency),
            "stages": latency,
            "arms": {a: summarize_arm(a, rs).to_json() for a, rs in group_by_arm(records).items()},
            "label": "results of the simulator's sensor models",
        }
        print(json.dumps(finite_json(summary), indent=2))
    else:
        rate = session.throughput()
        print(
            f"{config.name}: {session.episodes_run} episodes, {session.queries_written} queries in "
            f"{session.wall_s:.0f} s ({rate['episodes_per_hour']:.1f} episodes/h, "
            f"{rate['five_query_episodes_per_hour']:.1f} five-query episodes/h); results in {out}"
        )
    if session.failed_episodes:
        print(f"failed episodes (rerun to retry): {', '.join(session.failed_episodes)}", file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report
    from .results import finite_json

    path, summary = write_report(Path(args.run), Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps(finite_json(summary), indent=2))
    else:
        print(f"report: {path}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from .config import expand_arms, load_eval_config, named_configs

    rows: list[dict[str, Any]] = []
    for name in named_configs():
        c = load_eval_config(name)
        arms = expand_arms(c.arms)
        rows.append(
            {
                "name": name,
                "description": c.description,
                "split": c.split,
                "episodes_per_arm": len(c.scene_seeds) * c.starts_per_scene,
                "queries_per_episode": c.queries_per_episode,
                "arms": [a.name for a in arms],
                "time_limit_s": c.time_limit_s,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(
                f"{r['name']:<10} {r['split']:<4} {r['episodes_per_arm']:>3} episodes x {r['queries_per_episode']} "
                f"queries x {len(r['arms']):>2} arms, {r['time_limit_s']:.0f} s limit: {r['description']}"
            )
    return 0
