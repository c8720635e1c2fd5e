"""``peekpass tune``: run a tuning job from the command line and print its Pareto front.

``peekpass tune --scenario overtake --range alpha_peek=0.05:0.5:6 --range
eps_peek=0:0.1:5 --seeds 3`` runs every setting of the grid on seeds 0..2
(seeds stay below 1000, the tuning range of the evaluation protocol), stores
the job in ``--out``/``tuning.sqlite3`` (episodes reused by later jobs), shows
a tqdm progress bar with ETA and prints the front: one line per front point,
or one JSON object with ``--json``. ``--resume JOB`` continues an interrupted
job. ``--range`` (not ``--vary``, which ``sweep`` uses with another meaning).

Reference: A. Sharma and J. P. How, "Look Before You Leap".
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from experiments.errors import UsageError
from experiments.tuning.engine import Progress, TuningEngine, job_points
from experiments.tuning.grid import MAX_TUNING_SEED, ParamRange, TuningSpec
from experiments.tuning.pareto import MeasureError, Point, progress_measure, safety_measure
from experiments.tuning.store import JobRecord, TuningStore

#: database file under ``--out``
DB_NAME = "tuning.sqlite3"


def _field_message(exc: ValidationError) -> str:
    first = exc.errors()[0]
    loc = ".".join(str(p) for p in first.get("loc", ()))
    return f"{loc}: {first.get('msg')}" if loc else str(first.get("msg"))


def spec_from_args(args: argparse.Namespace) -> TuningSpec:
    """Raises: UsageError naming the bad flag or field."""
    if not args.scenario:
        raise UsageError("--scenario is required (or --resume JOB)")
    if not args.ranges:
        raise UsageError("give at least one --range NAME=LO:HI:N")
    if not 1 <= args.seeds <= MAX_TUNING_SEED:
        raise UsageError(f"--seeds must be in 1..{MAX_TUNING_SEED} (seeds from {MAX_TUNING_SEED} up are for "
                         f"evaluation), got {args.seeds}")
    try:
        ranges = tuple(ParamRange.parse(text) for text in args.ranges)
    except ValidationError as exc:
        raise UsageError(f"--range: {_field_message(exc)}") from None
    except ValueError as exc:
        raise UsageError(f"--range: {exc}") from None
    try:
        speeds = tuple(float(v) for v in args.speeds.split(",") if v.strip()) if args.speeds else ()
    except ValueError:
        raise UsageError(f"--speeds must be comma-separated numbers, got {args.speeds!r}") from None
    try:
        return TuningSpec(scenario=args.scenario, planner=args.planner, ranges=ranges,
                          seeds=tuple(range(args.seeds)), human_speeds_mps=speeds, max_time_s=args.max_time,
                          stack="raw" if getattr(args, "raw", False) else "shipped")
    except ValidationError as exc:
        raise UsageError(_field_message(exc)) from None


def point_json(point: Point) -> dict[str, Any]:
    """A point as plain JSON (spreads as mean, lo, hi, std)."""
    return {
        "setting": point.setting, "on_front": point.on_front, "episodes": point.episodes,
        "failures": point.failures, "keys": list(point.keys),
        "progress": point.progress.__dict__, "safety": point.safety.__dict__,
    }


def _print_front(job: JobRecord, points: list[Point], progress: str, safety: str) -> None:
    front = sorted((p for p in points if p.on_front), key=lambda p: p.progress.mean)
    print(f"job {job.job_id} ({job.spec.stack} stack): {job.status}, {job.done}/{job.total} episodes "
          f"({job.failed} failed to run); "
          f"front {len(front)} of {len(points)} settings ({progress} vs {safety})")
    for p in front:
        setting = " ".join(f"{k}={v:g}" for k, v in p.setting.items())
        print(f"  {setting:<40} {progress} {p.progress.mean:8.2f} [{p.progress.lo:.2f}, {p.progress.hi:.2f}]  "
              f"{safety} {p.safety.mean:7.2f} [{p.safety.lo:.2f}, {p.safety.hi:.2f}]  "
              f"failures {p.failures}/{p.episodes}")


def cli_tune(args: argparse.Namespace) -> int:
    """Handler of ``peekpass tune``; 0 when the job finished, 1 when it did not."""
    from tqdm import tqdm

    try:
        progress_measure(args.progress_measure)
        safety_measure(args.safety)
    except MeasureError as exc:
        raise UsageError(str(exc)) from None
    store = TuningStore(Path(args.out) / DB_NAME)
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.resume:
        job = store.get_job(args.resume)
        if job is None:
            raise UsageError(f"no tuning job {args.resume!r} in {store.path}")
        if job.status == "succeeded":
            raise UsageError(f"job {job.job_id} already finished")
        job = store.resume_job(job.job_id)
        assert job is not None
    else:
        job = store.create_job(spec_from_args(args))
    engine = TuningEngine(store, workers=args.workers, cluster=args.cluster, nice=0)
    with tqdm(total=job.total, desc=f"tune {job.job_id}", unit="ep", file=sys.stderr,
              disable=args.json and not sys.stderr.isatty()) as bar:
        def on_progress(p: Progress) -> None:
            bar.n = p.done + p.failed
            bar.refresh()

        try:
            job = engine.run(job.job_id, on_progress=on_progress)
        except KeyboardInterrupt:
            store.finish_job(job.job_id, "interrupted", "stopped from the keyboard")
            print(f"interrupted: resume with peekpass tune --out {args.out} --resume {job.job_id}",
                  file=sys.stderr)
            raise
    points = job_points(store, job, args.progress_measure, args.safety)
    if args.json:
        print(json.dumps({"job": job.job_id, "status": job.status, "total": job.total, "done": job.done,
                          "failed": job.failed, "stack": job.spec.stack, "progress_measure": args.progress_measure, "safety": args.safety,
                          "points": [point_json(p) for p in points],
                          "front": [point_json(p) for p in points if p.on_front]}, sort_keys=True))
    else:
        _print_front(job, points, args.progress_measure, args.safety)
    return 0 if job.status == "succeeded" else 1
