"""``peekpass bench predictor``: latency of one prediction call of each learned predictor.

Social GAN (Gupta et al., CVPR 2018) and the residual mixture ``resmix``
(:mod:`planner.prediction.resmix`) as the planner calls them: one scene of
``--humans`` humans (default 20) x 20 samples, histories of 8 observed steps.
Two cases are timed in the same run:

- ``model_step``: 8 positions at 0.4 s, 12 steps out at 0.4 s (the models' own
  grid: the target case, p50 <= 6 ms for sgan and <= 3 ms for resmix);
- ``planner_step``: 33 positions at 0.1 s resampled in, 48 steps out at 0.1 s
  (what the planner passes online).

The constant-velocity predictor is timed beside it when
``planner.prediction.cv`` is importable. Each case is warmed up, then timed
``--repeats`` times (default 300) with ``time.perf_counter``; p50/p95/mean in ms,
plus the p50 of the thread's CPU time. The load average at the start is
reported so a run on a busy shared machine can be recognised.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import numpy as np
import torch

from experiments.errors import UsageError
from planner.prediction import resmix, sgan
from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor

SAMPLES = 20
WARMUP = 30
#: model_step p50 targets [ms] per learned predictor.
TARGET_P50_MS = {"sgan": 6.0, "resmix": 3.0}


def _walkers(humans: int, k: int, dt_s: float, seed: int) -> np.ndarray:
    """``(humans, k, 2)`` [m] straight walks with random speed and heading."""
    rng = np.random.default_rng(seed)
    start = rng.uniform([0.0, -1.5], [20.0, 1.5], size=(humans, 2))
    vel = rng.normal(0.0, 1.0, size=(humans, 2))
    t = (np.arange(k) - (k - 1)) * dt_s
    hist: np.ndarray = start[:, None, :] + t[None, :, None] * vel[:, None, :]
    return hist


def time_predictor(predictor: Predictor, request: PredictionRequest, repeats: int) -> dict[str, float]:
    """Latency of ``predictor.predict(request)``: wall-clock p50, p95, mean [ms].

    Also the p50 of the calling thread's CPU time (``cpu_p50_ms``), which a
    busy shared machine inflates far less than wall-clock time (with one torch
    thread all the work runs on the calling thread).
    """
    for _ in range(WARMUP):
        predictor.predict(request)
    wall, cpu = np.empty(repeats), np.empty(repeats)
    for i in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        predictor.predict(request)
        wall[i], cpu[i] = time.perf_counter() - t0, time.thread_time() - c0
    ms, cpu_ms = wall * 1e3, cpu * 1e3
    return {
        "p50_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "mean_ms": float(ms.mean()),
        "cpu_p50_ms": float(np.median(cpu_ms)),
    }


def run(args: argparse.Namespace) -> int:
    """Time the shipped Social GAN, resmix and CV; print a table or JSON."""
    humans = args.humans or 20
    repeats = args.repeats or 300
    if humans < 1 or repeats < 1:
        raise UsageError("--humans and --repeats must be >= 1")
    try:
        predictors: list[Predictor] = [sgan.load_default_predictor(), resmix.load_default_predictor()]
    except (sgan.WeightsError, resmix.WeightsError) as exc:
        raise UsageError(str(exc)) from None
    predictors.append(ConstantVelocityPredictor())
    cases = {
        "model_step": PredictionRequest(_walkers(humans, 8, 0.4, 0), 0.4, 12, SAMPLES, seed=0),
        "planner_step": PredictionRequest(_walkers(humans, 33, 0.1, 0), 0.1, 48, SAMPLES, seed=0),
    }
    rows: list[dict[str, Any]] = []
    for predictor in predictors:
        for case, request in cases.items():
            rows.append({"predictor": predictor.name, "case": case, **time_predictor(predictor, request, repeats)})
    p50 = {r["predictor"]: r["p50_ms"] for r in rows if r["case"] == "model_step"}
    meets = {name: bool(p50[name] <= limit) for name, limit in TARGET_P50_MS.items()}
    payload = {
        "benchmark": "predictor",
        "humans": humans,
        "samples": SAMPLES,
        "repeats": repeats,
        "torch_threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "target_p50_ms": TARGET_P50_MS,
        "meets_target": meets,
        "results": rows,
    }
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print(
            f"{humans} humans x {SAMPLES} samples, {repeats} repeats, torch threads "
            f"{payload['torch_threads']}, load average {payload['load_average_1min']:.2f}"
        )
        print(f"{'predictor':<10} {'case':<13} {'p50 ms':>8} {'p95 ms':>8} {'mean ms':>8} {'cpu p50':>8}")
        for r in rows:
            print(
                f"{r['predictor']:<10} {r['case']:<13} {r['p50_ms']:>8.2f} {r['p95_ms']:>8.2f} "
                f"{r['mean_ms']:>8.2f} {r['cpu_p50_ms']:>8.2f}"
            )
        for name, limit in TARGET_P50_MS.items():
            print(f"target: {name} model_step p50 <= {limit:g} ms: {'met' if meets[name] else 'NOT met'}")
    return 0
