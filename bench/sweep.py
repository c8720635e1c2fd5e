"""``peekpass bench sweep``: how fast the sweep engines run the R2 grid, and how they scale.

The R2 grid is the length figure of ``experiments.sweeps.figures`` (hallways of
25, 50 and 100 m, walkers at 0-3.5 m/s, 5 evaluation seeds; Sharma & How,
"Look Before You Leap", §V) for the four planners of its verdict, ``peek`` and
the paper's baselines CADRL, PSMM and HATEB, with the default CVM-S predictor:
900 episodes (the figure also runs the ``blind`` reference arm, 1125 in all).

Each engine runs the same episodes through ``experiments.sweeps.runner.
iter_outcomes`` (no episode store, so nothing is reused): ``pool:N`` the local
process pool of ``peekpass sweep --workers N``, ``dask:N`` a Dask LocalCluster
of N single-threaded worker processes on 127.0.0.1, as ``peekpass sweep
--cluster`` drives one. Per engine it reports wall time, episodes/s, episodes/s
per worker, the mean wall and CPU time of an episode inside the workers, and
the full grid's wall time estimated two ways: from the measured rate, and
from the CPU time on as many free cores as workers (what a quiet machine
gives when the engine scales; on a shared machine the rate mostly measures
the other processes). The Dask cluster's start-up is
timed apart from its episodes; the pool's start is inside its wall time.

``--episodes N`` runs a fixed random subset (seed 0) of the grid, the same for
every engine, so the rate is an unbiased estimate of the grid's; ``--quick``
takes the length figure's quick grid instead; ``--max-time`` caps the
simulated time of every episode (tests). Target (issue 20): the full grid in
<= 10 minutes on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from experiments.errors import UsageError
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.figures import FIGURES, PAPER_BASELINES, SweepOptions
from experiments.sweeps.runner import EpisodeOutcome, iter_outcomes

#: the planners of R2's verdict (the length figure's arms without the blind reference)
R2_PLANNERS = ("peek", *PAPER_BASELINES)
#: engines run by default: the process pool and Dask, 1 and 2 workers
DEFAULT_ENGINES = ("pool:2", "dask:1", "dask:2")
ENGINE_KINDS = ("pool", "dask")
#: the full R2 grid on 2 workers must take at most this [s]
TARGET_FULL_GRID_S = 600.0
#: the seed of the subset drawn by ``--episodes``
SUBSET_SEED = 0


@dataclass(frozen=True)
class EngineResult:
    """One engine's run of the episodes.

    Attributes:
        engine: ``pool:N`` or ``dask:N``.
        workers: worker processes.
        episodes: episodes run; ``failed`` of them raised.
        startup_s: cluster start-up before the first episode (0 for the pool) [s].
        wall_s: from submitting the first episode to the last result [s].
        episodes_per_s: ``episodes / wall_s``; ``per_worker`` divides it by ``workers``.
        episode_s_mean: mean wall time of one episode inside its worker [s].
        episode_cpu_s_mean: mean CPU time of one episode in its worker [s]:
            what an episode costs whatever else runs on the machine.
        full_grid_s: the full grid's estimated wall time at this rate [s].
        full_grid_cpu_s: the full grid's wall time on ``workers`` free cores,
            from the CPU time (``grid_size * episode_cpu_s_mean / workers``) [s].
        cpu_by_planner: per planner, its episodes, their mean CPU time [s] and their share
            of the run's CPU time: where the grid's time goes.
    """

    engine: str
    workers: int
    episodes: int
    failed: int
    startup_s: float
    wall_s: float
    episodes_per_s: float
    per_worker: float
    episode_s_mean: float
    episode_cpu_s_mean: float
    full_grid_s: float
    full_grid_cpu_s: float
    cpu_by_planner: dict[str, dict[str, float]] = field(default_factory=dict)


def planner_cpu(outcomes: Sequence[EpisodeOutcome]) -> dict[str, dict[str, float]]:
    """Per planner (in order of first appearance): ``episodes``, ``cpu_s_mean`` and ``cpu_share``
    (its episodes' CPU time over all of ``outcomes``')."""
    total = sum(o.cpu_s for o in outcomes)
    by: dict[str, list[float]] = {}
    for o in outcomes:
        by.setdefault(o.config.planner, []).append(o.cpu_s)
    return {
        name: {"episodes": len(cpu), "cpu_s_mean": round(float(np.mean(cpu)), 3),
               "cpu_share": round(sum(cpu) / total, 3) if total > 0 else float("nan")}
        for name, cpu in by.items()
    }


def r2_grid(quick: bool = False) -> list[EpisodeConfig]:
    """The length figure's episodes for the four planners of R2's verdict (900; ``quick``: 8)."""
    configs = FIGURES["length"].build(SweepOptions(quick=quick))
    return [c for c in configs if c.planner in R2_PLANNERS]


def pick_episodes(configs: Sequence[EpisodeConfig], count: int | None) -> list[EpisodeConfig]:
    """``count`` configs drawn without replacement (fixed seed), in grid order; all for None."""
    if count is None or count >= len(configs):
        return list(configs)
    if count < 1:
        raise UsageError("--episodes must be at least 1")
    chosen = np.random.default_rng(SUBSET_SEED).choice(len(configs), size=count, replace=False)
    return [configs[i] for i in sorted(chosen)]


def parse_engines(text: str | None) -> list[tuple[str, int]]:
    """``"pool:2,dask:1"`` -> ``[("pool", 2), ("dask", 1)]``.

    Raises: UsageError for an unknown kind or a worker count below 1.
    """
    engines: list[tuple[str, int]] = []
    for item in (text.split(",") if text else DEFAULT_ENGINES):
        kind, _, count = item.strip().partition(":")
        if kind not in ENGINE_KINDS or not count.isdigit() or int(count) < 1:
            raise UsageError(f"--engines takes KIND:WORKERS items with KIND in {ENGINE_KINDS}, got {item!r}")
        engines.append((kind, int(count)))
    return engines


@contextmanager
def _dask_cluster(workers: int) -> Iterator[str]:
    """A LocalCluster of ``workers`` single-threaded processes on 127.0.0.1; yields its address."""
    try:
        from distributed import LocalCluster
    except ImportError as exc:
        raise UsageError("dask engines need dask distributed: pip install 'peekpass[cluster]'") from exc
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        yield str(cluster.scheduler_address)


def run_engine(kind: str, workers: int, configs: Sequence[EpisodeConfig], grid_size: int) -> EngineResult:
    """Run ``configs`` on one engine and time it; ``grid_size`` scales the full-grid estimate."""
    start = time.perf_counter()
    with (_dask_cluster(workers) if kind == "dask" else _no_cluster()) as address:
        ready = time.perf_counter()
        outcomes = list(iter_outcomes(configs, workers=workers, cluster=address))
        done = time.perf_counter()
    wall = done - ready
    rate = len(outcomes) / wall if wall > 0 else float("nan")
    cpu_mean = float(np.mean([o.cpu_s for o in outcomes])) if outcomes else float("nan")
    return EngineResult(
        engine=f"{kind}:{workers}", workers=workers, episodes=len(outcomes),
        failed=sum(not o.ok for o in outcomes),
        startup_s=round(ready - start, 2), wall_s=round(wall, 2),
        episodes_per_s=round(rate, 3), per_worker=round(rate / workers, 3),
        episode_s_mean=round(float(np.mean([o.wall_s for o in outcomes])), 3) if outcomes else float("nan"),
        episode_cpu_s_mean=round(cpu_mean, 3),
        full_grid_s=round(grid_size / rate, 1) if rate > 0 else float("nan"),
        full_grid_cpu_s=round(grid_size * cpu_mean / workers, 1),
        cpu_by_planner=planner_cpu(outcomes),
    )


@contextmanager
def _no_cluster() -> Iterator[None]:
    yield None


def run(args: argparse.Namespace) -> int:
    """Entry point of ``peekpass bench sweep``."""
    quick = bool(getattr(args, "quick", False))
    grid = r2_grid(quick)
    configs = pick_episodes(grid, getattr(args, "episodes", None))
    max_time = getattr(args, "max_time", None)
    if max_time is not None:
        if not max_time > 0:
            raise UsageError("--max-time must be above 0 seconds")
        configs = [replace(c, max_time_s=float(max_time)) for c in configs]
    engines = parse_engines(getattr(args, "engines", None))
    results: list[EngineResult] = []
    for kind, workers in engines:
        results.append(run_engine(kind, workers, configs, len(grid)))
        print(f"bench sweep: {kind}:{workers} done, {results[-1].wall_s:.1f} s", file=sys.stderr, flush=True)
    by_name = {r.engine: r for r in results}
    report: dict[str, object] = {
        "grid": "R2 quick" if quick else "R2",
        "grid_episodes": len(grid),
        "episodes": len(configs),
        "max_time_s": max_time,
        "engines": [asdict(r) for r in results],
    }
    if "dask:1" in by_name and "dask:2" in by_name:
        report["dask_speedup_2_over_1"] = round(by_name["dask:2"].episodes_per_s / by_name["dask:1"].episodes_per_s, 2)
    two = [r for r in results if r.workers == 2]
    if two and not quick and max_time is None:
        report["targets_met"] = {f"full_grid<={TARGET_FULL_GRID_S:g}s on 2 workers ({r.engine}, estimate)":
                                 r.full_grid_s <= TARGET_FULL_GRID_S for r in two}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"sweep bench: {report['grid']} grid of {len(grid)} episodes, ran {len(configs)}")
        for r in results:
            print(f"  {r.engine:<7} {r.episodes:4d} ep ({r.failed} failed) in {r.wall_s:8.1f} s "
                  f"(+{r.startup_s:.1f} s start): {r.episodes_per_s:.3f} ep/s, {r.per_worker:.3f} ep/s "
                  f"per worker, episode {r.episode_s_mean:.2f} s ({r.episode_cpu_s_mean:.2f} s CPU); "
                  f"full grid ~{r.full_grid_s:.0f} s (~{r.full_grid_cpu_s:.0f} s on free cores)")
            print("          CPU by planner: " + ", ".join(
                f"{name} {c['cpu_s_mean']:.2f} s/episode ({100 * c['cpu_share']:.0f} %)"
                for name, c in r.cpu_by_planner.items()))
        for key in ("dask_speedup_2_over_1", "targets_met"):
            if key in report:
                print(f"  {key}: {report[key]}")
    return 1 if any(r.failed for r in results) else 0
