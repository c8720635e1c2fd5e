"""Run a list of episodes: resumable, in local processes or on a Dask cluster.

Each finished episode is stored as one JSON file ``OUT/episodes/<key>.json``
named by its config hash (``EpisodeConfig.key``); a re-run loads those and
runs only what is missing. Episodes run through joblib's process pool locally
(one torch thread per worker, so ``--workers N`` uses N cores) or, with
``--cluster ADDRESS``, as Dask futures on a distributed scheduler. Results are
written by the driving process as they arrive, so the workers never need the
output folder. Failed episodes are reported, kept out of the store (a re-run
tries them again) and never turned into numbers. ``iter_outcomes`` is the
engine under ``run_sweep`` and the tuning jobs (``experiments.tuning``): with
``nice`` (or a ``stop`` event) it runs even a single worker in a separate
low-priority process, a ``stop`` ends a run early, and a worker that dies
fails the run (``WorkerDied``) instead of leaving it waiting.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways" (the experiments of §V).
"""

from __future__ import annotations

import json
import math
import os
import queue
import tempfile
import threading
import time
import traceback
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from experiments.episode import run_episode
from experiments.highway import HighwayLanedConfig, run_highway_episode
from experiments.sweeps.config import EpisodeConfig
from perception import parse_perception_spec
from planner.registry import make_episode_planner

#: how often a waiting local run checks its stop event [s]
STOP_POLL_S = 0.2


@dataclass(frozen=True)
class EpisodeOutcome:
    """What one episode produced.

    Attributes:
        config: the episode's configuration.
        metrics: flat metric name -> value (empty when the episode failed).
        wall_s: wall-clock time the episode took [s].
        error: empty on success, else the exception's one-line description.
        cpu_s: CPU time of the worker process over the episode [s] (0 in
            outcomes stored before it was recorded); unlike ``wall_s`` it does
            not grow when other processes compete for the cores.
    """

    config: EpisodeConfig
    metrics: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    error: str = ""
    cpu_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.error

    def to_json(self) -> dict[str, Any]:
        return {
            "key": self.config.key,
            "config": self.config.to_dict(),
            "metrics": self.metrics,
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
            "error": self.error,
        }

    @staticmethod
    def from_json(data: dict[str, Any]) -> EpisodeOutcome:
        return EpisodeOutcome(
            config=EpisodeConfig.from_dict(data["config"]),
            metrics=dict(data["metrics"]),
            wall_s=float(data["wall_s"]),
            error=str(data.get("error", "")),
            cpu_s=float(data.get("cpu_s", 0.0)),
        )

    def row(self) -> dict[str, Any]:
        """One CSV row: the full config, the metrics, the wall time and any error.

        Config columns come first and win over a metric of the same name.
        """
        config = self.config.row_fields()
        metrics = {k: v for k, v in self.metrics.items() if k not in config}
        return {**config, **metrics, "wall_s": round(self.wall_s, 3), "error": self.error}


def _plain(value: Any) -> Any:
    """Turn numpy scalars into JSON-ready Python numbers (NaN/inf become None)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return str(value)


def _limit_threads() -> None:
    """One torch thread per worker process, so N workers use N cores."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a hard dependency
        return
    torch.set_num_threads(1)


def maneuver_timeline(labels: Sequence[str], dt_s: float) -> str:
    """Run-length code of the per-tick labels, ``LABEL:seconds`` joined by spaces, in time order."""
    parts: list[str] = []
    run_label, run_ticks = "", 0
    for label in [*labels, ""]:
        if label == run_label:
            run_ticks += 1
            continue
        if run_ticks:
            parts.append(f"{run_label}:{run_ticks * dt_s:.1f}")
        run_label, run_ticks = label, 1
    return " ".join(parts)


def _run_peekpass(config: EpisodeConfig) -> dict[str, Any]:
    planner = make_episode_planner(config.planner, config.seed, **config.params, **config.planner_choices)
    result = run_episode(
        config.scenario,
        planner,
        seed=config.seed,
        human_speed=config.human_speed_mps,
        width_m=config.width_m,
        density=config.density,
        max_time_s=config.max_time_s,
        rear_walkers=config.rear_walkers,
        hold_m=config.hold_m,
        perception=None if config.perception is None else parse_perception_spec(config.perception),
        raw=config.stack == "raw",
        crowd_model=config.crowd_model,
        walker_speed_limit=config.walker_speed_limit_mps,
        hidden_speed_bound=config.hidden_speed_bound_mps,
    )
    metrics = dict(result.metrics)
    metrics["maneuver_timeline"] = maneuver_timeline(result.maneuvers, float(metrics.get("dt_s", 0.1)))
    if config.predictor is not None:  # the one that produced the last prediction (cv after a fallback)
        metrics["predictor_used"] = str(getattr(planner, "predictor_name", ""))
    return metrics


def _run_highway(config: EpisodeConfig) -> dict[str, Any]:
    planner = make_episode_planner(config.planner, config.seed, **config.params, **config.planner_choices)
    settings = HighwayLanedConfig()
    if config.max_time_s is not None:
        settings = settings.replace(max_time_s=config.max_time_s)
    result = run_highway_episode(planner, settings, seed=config.seed)
    metrics = dict(result.metrics)
    metrics["maneuver_timeline"] = maneuver_timeline(result.maneuvers, settings.dt_s)
    # The panic meter forks the peekpass simulator; highway-env episodes are not forked.
    metrics.setdefault("dodge_episodes", None)
    metrics.setdefault("panic_dodges", None)
    metrics.setdefault("rear_contacts", None)
    metrics.setdefault("robot_rear_contacts", None)
    metrics["stack"] = "raw"  # the highway adapter drives the planner's command (no governor)
    return metrics


def run_one(config_data: dict[str, Any]) -> dict[str, Any]:
    """Run one episode in the calling process; never raises (errors are returned).

    Takes and returns plain dicts so it travels to joblib and Dask workers.
    """
    _limit_threads()
    config = EpisodeConfig.from_dict(config_data)
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        raw = _run_highway(config) if config.env == "highway" else _run_peekpass(config)
        metrics = {name: _plain(value) for name, value in raw.items()}
        outcome = EpisodeOutcome(config, metrics, time.perf_counter() - start,
                                 cpu_s=time.process_time() - cpu_start)
    except Exception as exc:  # an episode failing must not stop the sweep
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(last.filename).name}:{last.lineno}"
        outcome = EpisodeOutcome(config, {}, time.perf_counter() - start, f"{type(exc).__name__}: {exc} ({where})",
                                 cpu_s=time.process_time() - cpu_start)
    return outcome.to_json()


class EpisodeStore:
    """Finished episodes on disk, one JSON file per config hash."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def path(self, config: EpisodeConfig) -> Path:
        return self.root / f"{config.key}.json"

    def load(self, config: EpisodeConfig) -> EpisodeOutcome | None:
        """The stored outcome for ``config``, or None (also for an unreadable file)."""
        path = self.path(config)
        if not path.is_file():
            return None
        try:
            outcome = EpisodeOutcome.from_json(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return outcome if outcome.config == config and outcome.ok else None

    def save(self, outcome: EpisodeOutcome) -> None:
        """Write atomically (temp file + rename) so a killed sweep leaves no half file."""
        fd, tmp = tempfile.mkstemp(dir=self.root, suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            json.dump(outcome.to_json(), handle, indent=1, sort_keys=True)
        os.replace(tmp, self.path(outcome.config))


def _local_results(configs: Sequence[EpisodeConfig], workers: int) -> Iterator[dict[str, Any]]:
    payloads = [c.to_dict() for c in configs]
    if workers <= 1:
        yield from (run_one(p) for p in payloads)
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered")
    yield from parallel(delayed(run_one)(p) for p in payloads)


class WorkerDied(RuntimeError):
    """A local episode worker process ended without being asked to (killed, out of memory)."""


def _episode_worker(nice: int, tasks: Any, results: Any) -> None:
    """Worker process: lower its priority, then run episodes from ``tasks`` until a None arrives."""
    os.nice(nice)
    _limit_threads()
    for payload in iter(tasks.get, None):
        results.put(run_one(payload))


def _niced_results(
    configs: Sequence[EpisodeConfig], workers: int, nice: int, stop: threading.Event | None
) -> Iterator[dict[str, Any]]:
    """Episodes in ``workers`` separate low-priority processes, started by spawn (never a fork of a
    threaded server).

    Written out rather than on a pool because a tuning job needs two things
    the pools of Python 3.11 do not both give: a set ``stop`` terminates the
    workers at once (episodes under way are dropped), and a worker that dies
    raises ``WorkerDied`` instead of leaving the run waiting for its result.
    """
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    tasks, results = ctx.Queue(), ctx.Queue()
    procs = [ctx.Process(target=_episode_worker, args=(nice, tasks, results), daemon=True,
                         name=f"peekpass-episodes-{i}") for i in range(max(1, min(workers, len(configs))))]
    for config in configs:
        tasks.put(config.to_dict())
    for _ in procs:
        tasks.put(None)
    for proc in procs:
        proc.start()
    try:
        for _ in configs:
            while True:
                if stop is not None and stop.is_set():
                    return
                try:
                    yield results.get(timeout=STOP_POLL_S)
                    break
                except queue.Empty:
                    dead = [p for p in procs if p.exitcode not in (None, 0)]
                    if dead:
                        raise WorkerDied(f"episode worker {dead[0].pid} ended with exit code {dead[0].exitcode}; "
                                         "the episodes it held did not finish") from None
    finally:
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(timeout=5.0)
        tasks.cancel_join_thread()
        results.cancel_join_thread()


def _cluster_results(
    configs: Sequence[EpisodeConfig], address: str, stop: threading.Event | None = None
) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise RuntimeError("--cluster needs dask distributed: pip install 'peekpass[cluster]'") from exc
    client = Client(address)
    try:
        futures = client.map(run_one, [c.to_dict() for c in configs], pure=False)
        for future in as_completed(futures):
            if stop is not None and stop.is_set():
                client.cancel(futures)
                return
            yield future.result()
    finally:
        client.close()


def iter_outcomes(
    configs: Sequence[EpisodeConfig],
    *,
    workers: int = 1,
    cluster: str | None = None,
    nice: int = 0,
    stop: threading.Event | None = None,
) -> Iterator[EpisodeOutcome]:
    """Run ``configs`` and yield each outcome as it arrives (not in config order).

    Args:
        configs: the episodes to run (none is looked up in a store).
        workers: local worker processes (ignored with ``cluster``).
        cluster: Dask scheduler address, or None to run locally.
        nice: above 0, local episodes run in separate processes at this niceness
            (even with one worker), so a live control loop on the same machine
            keeps the CPU first.
        stop: when set, no further outcome is yielded and local workers are
            terminated (Dask futures cancelled).
    """
    if cluster:
        results = _cluster_results(configs, cluster, stop)
    elif nice > 0 or stop is not None:
        results = _niced_results(configs, workers, nice, stop)
    else:
        results = _local_results(configs, workers)
    for data in results:
        yield EpisodeOutcome.from_json(data)


@dataclass
class SweepReport:
    """The outcomes of a sweep, in the order of its configs, plus what was reused."""

    outcomes: list[EpisodeOutcome]
    reused: int
    ran: int

    @property
    def failed(self) -> list[EpisodeOutcome]:
        return [o for o in self.outcomes if not o.ok]


def run_sweep(
    configs: Iterable[EpisodeConfig],
    out_dir: Path,
    *,
    workers: int = 1,
    cluster: str | None = None,
    desc: str = "sweep",
    progress: bool = True,
) -> SweepReport:
    """Run every config not already stored under ``out_dir/episodes``.

    Args:
        configs: the episodes (duplicates by key run once).
        out_dir: output folder; episodes go to ``out_dir/episodes``.
        workers: local worker processes (ignored with ``cluster``).
        cluster: Dask scheduler address, or None to run locally.
        desc: progress bar label.
        progress: show a tqdm progress bar (with ETA) on stderr.

    Returns:
        the outcomes in config order, with how many were reused and run.
    """
    unique = list({c.key: c for c in configs}.values())
    store = EpisodeStore(Path(out_dir) / "episodes")
    done: dict[str, EpisodeOutcome] = {}
    for config in unique:
        stored = store.load(config)
        if stored is not None:
            done[config.key] = stored
    todo = [c for c in unique if c.key not in done]
    reused = len(done)
    with tqdm(total=len(todo), desc=desc, unit="ep", disable=not progress or not todo) as bar:
        for outcome in iter_outcomes(todo, workers=workers, cluster=cluster):
            if outcome.ok:
                store.save(outcome)
            else:
                bar.write(f"episode {outcome.config.key} failed: {outcome.error}")
            done[outcome.config.key] = outcome
            bar.update(1)
    return SweepReport([done[c.key] for c in unique], reused=reused, ran=len(todo))
