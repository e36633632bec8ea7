"""``sage eval parity``: the same scene, start and queries in both run modes, side by side.

DESIGN.md rule 2 says the synchronous runner (how every result in docs/results.md is produced) and the
distributed stack (how a robot runs) are the same cores with the same behaviour. This command checks it
on one home: it runs the queries in the runner, then as separate processes over Zenoh (the demo's stack),
judges both against the same ground truth and prints, per query, each mode's outcome, path length and
SPL. Both modes measure the path the same way (the motion navigation reports for each action, summed by
the coordinator's task record), so a difference is a difference in behaviour. Process mode is paced by
the scorer and detector but not stepped in lockstep, so exact trajectories differ; the targets found
should not.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sage.demo import map_targets, pick_targets, run_demo
from sage.runner import SyncRunner
from sage.scenes.generator import generate_scene
from sage.stack import StackConfig, build_cores

from .judge import judge_run

PrintFn = Callable[[str], None]


@dataclass(frozen=True)
class ModeResult:
    """One query in one run mode, as judged."""

    outcome: str
    success: bool
    path_length_m: float
    spl: float
    sim_time_s: float

    @classmethod
    def of(cls, judgement: Mapping[str, Any]) -> ModeResult:
        """From a judgement's JSON (:meth:`QueryJudgement.to_json`), as both modes record it."""
        return cls(
            str(judgement["outcome"]),
            bool(judgement["success"]),
            float(judgement["path_length_m"]),
            float(judgement["spl"]),
            float(judgement["sim_time_s"]),
        )


@dataclass(frozen=True)
class ParityRow:
    """One query in both modes."""

    prompt: str
    synchronous: ModeResult
    processes: ModeResult

    @property
    def same_success(self) -> bool:
        return self.synchronous.success == self.processes.success


@dataclass(frozen=True)
class ParityReport:
    """Every query of a parity run, and whether both modes found the same targets."""

    scene: str
    rows: list[ParityRow]
    synchronous_wall_s: float
    processes_wall_s: float

    @property
    def same_targets_found(self) -> bool:
        return all(row.same_success for row in self.rows)

    def to_json(self) -> dict[str, Any]:
        return {
            "scene": self.scene,
            "label": "results of the simulator's perception sensor models, not of BLIP-2 or YOLO-E",
            "same_targets_found": self.same_targets_found,
            "synchronous_wall_s": round(self.synchronous_wall_s, 1),
            "processes_wall_s": round(self.processes_wall_s, 1),
            "queries": [
                {"prompt": r.prompt, "synchronous": asdict(r.synchronous), "processes": asdict(r.processes)}
                for r in self.rows
            ],
        }

    def table(self) -> str:
        """A plain-text table, one line per query."""
        lines = [
            f"{'query':<16} {'runner':<28} {'processes':<28} same",
            f"{'':<16} {'outcome  path m   SPL':<28} {'outcome  path m   SPL':<28}",
        ]
        for r in self.rows:
            cells = [
                f"{m.outcome:<9}{m.path_length_m:6.1f}  {m.spl:4.2f}{' ok' if m.success else ''}"
                for m in (r.synchronous, r.processes)
            ]
            lines.append(f"{r.prompt:<16} {cells[0]:<28} {cells[1]:<28} {'yes' if r.same_success else 'NO'}")
        verdict = "the same targets found in both modes" if self.same_targets_found else "the modes differ"
        lines.append(
            f"{verdict} (runner {self.synchronous_wall_s:.0f} s wall, processes {self.processes_wall_s:.0f} s)"
        )
        return "\n".join(lines)


def run_parity(
    out_dir: Path,
    scene_seed: int,
    targets: Sequence[str] | None = None,
    num_queries: int = 3,
    time_limit_s: float = 300.0,
    seed: int = 0,
    time_scale: float = 2.0,
    print_fn: PrintFn = print,
) -> ParityReport:
    """Run ``targets`` (categories or phrases; default: the demo's choice) in the runner, then as
    processes; see the module docstring."""
    scene = generate_scene(scene_seed)
    queries = list(targets) if targets else pick_targets(scene, num_queries)
    mappings = map_targets(queries, scene)

    print_fn(f"synchronous runner: {', '.join(queries)} in {scene.name}")
    started = time.monotonic()
    cores = build_cores(StackConfig(), scene, seed)
    runner = SyncRunner(cores)
    synchronous = []
    for prompt in queries:
        judgement = judge_run(
            runner.run_query(prompt, time_limit_s=time_limit_s), mappings[prompt], cores.sim
        )
        synchronous.append(ModeResult.of(judgement.to_json()))
        print_fn(
            f"  {prompt!r}: {judgement.outcome}, path {judgement.path_length_m:.1f} m, SPL {judgement.spl:.2f}"
        )
    synchronous_wall_s = time.monotonic() - started

    print_fn("processes over Zenoh:")
    started = time.monotonic()
    demo = run_demo(
        out_dir,
        scene_seed=scene_seed,
        targets=queries,
        time_limit_s=time_limit_s,
        seed=seed,
        time_scale=time_scale,
        print_fn=lambda line: print_fn(f"  {line}"),
    )
    processes_wall_s = time.monotonic() - started
    rows = [
        ParityRow(prompt, sync, ModeResult.of(query["judgement"]))
        for prompt, sync, query in zip(queries, synchronous, demo.queries, strict=True)
    ]
    return ParityReport(scene.name, rows, synchronous_wall_s, processes_wall_s)
