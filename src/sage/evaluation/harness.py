"""``sage eval``: run an experiment's episodes in parallel worker processes, resumably.

The parent plans every (arm, scene, start) episode, skips the queries already in ``results.jsonl``,
and hands the rest to a pool of worker processes, one episode per task (forked from the parent where
that is safe, spawned otherwise: :func:`start_method`). Each worker builds its own cores (the text
encoder loads once per worker process and is cached there) and sends one JSON line per judged query
back through a queue; only the parent writes the file (flush + fsync per line),
so an interrupted run resumes where it stopped and gives the same totals. Between processes only JSON
text travels (tasks and records), never pickled objects of ours.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sage.common.config import ConfigError
from sage.scenes.generator import generate_scene

from .config import EvalConfig, expand_arms, stack_config
from .episode import EpisodeTask, run_episode
from .episodes import EpisodeSpec, pending, plan_episodes
from .results import (
    ResultStore,
    code_version,
    config_digest,
    done_keys,
    machine_info,
    read_run_json,
    write_run_json,
)
from .targets import TargetMapping, resolve_target, target_vocabulary

log = logging.getLogger(__name__)

_worker_queue: Any = None
_DRAIN_TIMEOUT_S = 30.0
"""How long to wait for the last records after every worker finished (they are normally already queued)."""
_POLL_S = 0.05
"""How long the parent waits for a record before it looks at the finished episodes: short, because a
run is over only once the last episode is seen to be done, and the parent does nothing else."""


@dataclass
class SessionSummary:
    """What one invocation did, and how fast (also appended to ``run.json``'s ``sessions``)."""

    started: str
    code_version: str
    workers: int
    episodes_planned: int
    episodes_run: int = 0
    queries_written: int = 0
    wall_s: float = 0.0
    worker_cpu_s: float = 0.0
    sim_s: float = 0.0
    failed_episodes: list[str] = field(default_factory=list)
    interrupted: bool = False
    start_method: str | None = None
    """How the worker processes started ("fork" or "spawn"); None when the episodes ran in this process."""

    def throughput(self) -> dict[str, float]:
        """Episodes and queries per hour of wall time; sim seconds per wall second; CPU per query."""
        hours = self.wall_s / 3600.0
        return {
            "episodes_per_hour": self.episodes_run / hours if hours > 0 else 0.0,
            "queries_per_hour": self.queries_written / hours if hours > 0 else 0.0,
            "five_query_episodes_per_hour": self.queries_written / hours / 5.0 if hours > 0 else 0.0,
            "sim_s_per_wall_s": self.sim_s / self.wall_s if self.wall_s > 0 else 0.0,
            "worker_cpu_s_per_query": self.worker_cpu_s / self.queries_written
            if self.queries_written
            else 0.0,
            "worker_cpu_s_per_sim_s": self.worker_cpu_s / self.sim_s if self.sim_s > 0 else 0.0,
        }

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), **self.throughput()}


def plan(config: EvalConfig) -> list[EpisodeSpec]:
    """Every episode of the experiment (the scenes are generated to read their categories).

    With ``targets`` the queries are phrases: a scene's pool is the phrases naming a category it holds.
    """
    scenes = [(seed, generate_scene(seed).categories()) for seed in config.scene_seeds]
    if config.targets:
        mappings = target_mappings(config)
        scenes = [
            (seed, [p for p, m in mappings.items() if set(m.categories) & set(present)])
            for seed, present in scenes
        ]
    arms = [a.name for a in expand_arms(config.arms)]
    return plan_episodes(arms, scenes, config.starts_per_scene, config.queries_per_episode, config.query_seed)


def target_mappings(config: EvalConfig) -> dict[str, TargetMapping]:
    """Each target phrase of the config with the categories it names (empty without ``targets``)."""
    if not config.targets:
        return {}
    from sage.common.text_encoder import shared_text_encoder

    vocabulary = target_vocabulary()
    return {
        p: resolve_target(p, vocabulary, shared_text_encoder, config.target_categories)
        for p in config.targets
    }


def _without_instance(tree: Any) -> Any:
    """A config dump without the per-process ``instance`` names (they hold host and pid)."""
    if isinstance(tree, dict):
        return {k: _without_instance(v) for k, v in tree.items() if k != "instance"}
    return tree


def run_info(config: EvalConfig, episodes: list[EpisodeSpec]) -> dict[str, Any]:
    """The provenance part of ``run.json``: config, digest, arms' effective stacks, episodes, seeds."""
    arms = expand_arms(config.arms)
    first = stack_config(config, arms[0])
    return {
        "name": config.name,
        "config": config.model_dump(mode="json"),
        "config_digest": config_digest(config),
        "arms": {
            a.name: {
                "policy": a.policy,
                "memory": a.memory,
                "overrides": a.overrides,
                "description": a.description,
                "stack": _without_instance(stack_config(config, a).model_dump(mode="json")),
            }
            for a in arms
        },
        "episodes": sorted(
            {(e.scene_seed, e.start_index, e.queries) for e in episodes}, key=lambda e: (e[0], e[1])
        ),
        "seeds": {
            "query_seed": config.query_seed,
            "scene_seeds": list(config.scene_seeds),
            "sim_seeds": list(range(config.starts_per_scene)),
            "perception_noise_seeds": {
                "scorer": first.scorer.sim.seed,
                "detector": first.detector.sim.seed,
                "memory": first.memory.sim.seed,
            },
        },
        "label": "results of the simulator's perception sensor models, not of BLIP-2, YOLO-E or OpenFusion",
    }


def run_evaluation(
    config: EvalConfig,
    out_dir: Path,
    workers: int | None = None,
    progress: bool = True,
    max_episodes: int | None = None,
) -> SessionSummary:
    """Run (or resume) ``config`` into ``out_dir``; returns this session's summary.

    ``max_episodes`` stops after that many pending episodes (a partial run, resumable later).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    previous = read_run_json(out_dir)
    if previous is not None and previous.get("config_digest") != config_digest(config):
        raise ConfigError(
            f"{out_dir} holds a run of a different config ({previous.get('name')!r}, digest "
            f"{str(previous.get('config_digest'))[:12]}); resume it with the same config or choose another --out"
        )
    version = code_version()
    versions = {str(s.get("code_version")) for s in (previous or {}).get("sessions", [])}
    if versions - {version}:
        log.warning(
            "%s was started with code version %s and is resumed with %s: its results will mix code versions",
            out_dir,
            ", ".join(sorted(versions)),
            version,
        )
    store = ResultStore(out_dir)
    done = done_keys(store.load())
    episodes = plan(config)
    todo = pending(episodes, done)
    if max_episodes is not None:
        todo = todo[:max_episodes]
    n_workers = workers or config.workers
    method = start_method()  # before the progress bar starts its monitor thread (the children never use it)
    session = SessionSummary(
        started=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        code_version=version,
        workers=n_workers,
        episodes_planned=len(todo),
    )
    info = {**run_info(config, episodes), "machine": machine_info()}
    info["sessions"] = [*(previous or {}).get("sessions", []), session.to_json()]
    write_run_json(out_dir, info)

    arms = {a.name: a for a in expand_arms(config.arms)}
    mappings = target_mappings(config)
    for mapping in mappings.values():
        log.info("target %s", mapping.describe())
    tasks = [
        EpisodeTask(
            spec=e,
            arm=arms[e.arm],
            stack=stack_config(config, arms[e.arm]),
            step_s=config.step_s,
            time_limit_s=config.time_limit_s,
            skip=frozenset(i for i, k in enumerate(e.query_keys()) if k in done),
            targets={q: mappings[q] for q in e.queries if q in mappings},
            home_changes=config.home_changes,
            fleet=config.fleet_of(arms[e.arm]),
        )
        for e in todo
    ]
    total = sum(len(t.spec.queries) - len(t.skip) for t in tasks)
    bar = tqdm(total=total, desc=config.name, unit="query", disable=not progress, dynamic_ncols=True)
    t0 = time.perf_counter()

    def write(record: dict[str, Any]) -> None:
        store.append(record)
        session.queries_written += 1
        session.worker_cpu_s += float(record["cpu_s"])
        session.sim_s += float(record["sim_time_s"])
        bar.update(1)
        bar.set_postfix_str(f"{record['arm']} {record['category']}: {'ok' if record['success'] else 'fail'}")

    try:
        if n_workers == 1 or len(tasks) <= 1:
            _run_here(tasks, write, session)
        else:
            _run_pool(tasks, write, session, n_workers, method)
    except KeyboardInterrupt:
        session.interrupted = True
        raise
    finally:
        bar.close()
        store.close()
        session.wall_s = time.perf_counter() - t0
        info["sessions"][-1] = session.to_json()
        write_run_json(out_dir, info)
    return session


def _run_here(
    tasks: list[EpisodeTask], write: Callable[[dict[str, Any]], None], session: SessionSummary
) -> None:
    _single_threaded_torch()
    for task in tasks:
        try:
            run_episode(task, write)
        except Exception:
            log.exception("episode %s failed", task.spec.episode_id)
            session.failed_episodes.append(task.spec.episode_id)
            continue
        session.episodes_run += 1


def _run_pool(
    tasks: list[EpisodeTask],
    write: Callable[[dict[str, Any]], None],
    session: SessionSummary,
    workers: int,
    method: str,
) -> None:
    ctx = multiprocessing.get_context(method)
    session.start_method = method
    records: Any = ctx.Queue()
    expected = {t.spec.episode_id: len(t.spec.queries) - len(t.skip) for t in tasks}
    received: dict[str, int] = dict.fromkeys(expected, 0)
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(records,)
    ) as pool:
        futures: dict[Future[str], EpisodeTask] = {pool.submit(_work, t.to_json()): t for t in tasks}
        finished: set[str] = set()
        idle_s = 0.0
        while futures or any(received[e] < expected[e] for e in finished):
            try:
                record = json.loads(records.get(timeout=_POLL_S))
                received[record["episode"]] += 1
                write(record)
                idle_s = 0.0
                continue
            except queue.Empty:
                idle_s += _POLL_S
            if not futures and idle_s > _DRAIN_TIMEOUT_S:
                missing = {e: expected[e] - received[e] for e in finished if received[e] < expected[e]}
                raise RuntimeError(f"workers finished but records never arrived: {missing}")
            for future in [f for f in futures if f.done()]:
                task = futures.pop(future)
                error = future.exception()
                if error is not None:
                    log.error("episode %s failed: %r", task.spec.episode_id, error)
                    session.failed_episodes.append(task.spec.episode_id)
                    expected[task.spec.episode_id] = received[task.spec.episode_id]
                else:
                    session.episodes_run += 1
                    expected[task.spec.episode_id] = int(future.result())
                    finished.add(task.spec.episode_id)


_FORK_UNSAFE_MODULES = ("torch", "zenoh", "moderngl")
"""Libraries whose threads or contexts a forked child inherits half-alive: a parent that imported one
spawns its workers instead."""


def start_method() -> str:
    """``fork`` where the parent is plain enough to copy, else ``spawn``.

    A spawned worker re-imports the harness (numpy, scipy, Open3D: about 1.5 s on the 2-core machine)
    before its first episode, which is most of a short run's start-up; a forked one starts with the
    parent's modules already loaded. Forking is safe only from a process that runs no other Python
    thread and holds none of the native runtimes in ``_FORK_UNSAFE_MODULES`` (torch's thread pools,
    Zenoh's async runtime, a GL context): ``sage eval`` from the command line is such a process, a test
    session or a notebook that used the stack usually is not. BLAS's worker threads are re-made in the
    child by OpenBLAS's own fork handler. Results do not depend on the method (tested).
    """
    if sys.platform != "linux" or threading.active_count() > 1:
        return "spawn"
    return "spawn" if any(m in sys.modules for m in _FORK_UNSAFE_MODULES) else "fork"


def _init_worker(records: Any) -> None:
    """Per worker process: torch on one thread, and the queue the records go back through."""
    global _worker_queue
    _single_threaded_torch()
    _worker_queue = records


def _single_threaded_torch() -> None:
    """The pool supplies the parallelism; one torch thread per process also keeps the text encoder's
    arithmetic the same whether episodes run here or in workers.

    A torch this process imported already is set directly; otherwise ``OMP_NUM_THREADS`` sets it when
    torch is first imported, if ever: a worker whose text vectors all come from the disk store never
    imports it, and importing it only to set a thread count cost every worker 1.5 s.
    """
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
    else:
        os.environ["OMP_NUM_THREADS"] = "1"


def _work(task_json: str) -> str:
    """One episode in a worker: records go through the queue; returns how many were sent."""
    count = 0

    def emit(record: dict[str, Any]) -> None:
        nonlocal count
        _worker_queue.put(json.dumps(record))
        count += 1

    run_episode(EpisodeTask.from_json(task_json), emit)
    return str(count)
