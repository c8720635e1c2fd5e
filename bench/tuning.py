"""``peekpass bench tuning``: the live control loop's tick time before and during a tuning job.

The risk-tuning workbench runs simulated episodes of the peek-and-pass planner
of Sharma & How ("Look Before You Leap") beside the live loop; its workers are
separate low-priority processes (``app.web.tuning``) so the loop keeps its tick
time. This benchmark starts ``peekpass serve`` in a child process on a free
127.0.0.1 port (simulator ``hallway-50`` with its demo mission, the default
planner unless ``--planner`` names another, throw-away data directory, no
viser), waits ``WARMUP_S``, samples ``GET /api/state`` every ``SAMPLE_S`` for
``--duration`` seconds (default 30) with no job, then starts a tuning job
(``JOB``: 4 x 3 settings x 2 seeds of ``overtake``) and samples as long again,
then cancels the job. It reports, for each phase, the loop rate (advance of
``seq``), the tick time ``tick_ms`` (median, p95, max) and the deadline
misses, and the episodes the job finished. Figures only: no target, exit 0.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import httpx

from app.settings import Settings
from bench.child import HOST, WARMUP_S, free_port, serve_child
from experiments.errors import UsageError

DEFAULT_DURATION_S = 30.0
SAMPLE_S = 0.1
JOB: dict[str, Any] = {
    "scenario": "overtake", "seeds": [0, 1],
    "ranges": [{"name": "alpha_peek", "lo": 0.05, "hi": 0.5, "n": 4}, {"name": "eps_peek", "lo": 0.0, "hi": 0.1, "n": 3}],
}


@dataclass(frozen=True)
class Phase:
    """The loop over one sampling window."""

    seconds: float
    loop_hz: float
    tick_ms_p50: float
    tick_ms_p95: float
    tick_ms_max: float
    deadline_misses: int
    samples: int


@dataclass(frozen=True)
class TuningLoadReport:
    nominal_hz: float
    idle: Phase
    during_job: Phase
    job_episodes_done: int
    job_episodes_total: int
    load_average_1min: tuple[float, float]


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


def _sample(client: httpx.Client, seconds: float) -> Phase:
    ticks: list[float] = []
    first = last = None
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        state = client.get("/api/state").json()
        now = (time.monotonic(), int(state["seq"]), int(state["deadline_misses"]))
        first = first or now
        last = now
        if state.get("tick_ms") is not None:
            ticks.append(float(state["tick_ms"]))
        time.sleep(SAMPLE_S)
    assert first is not None and last is not None
    span = last[0] - first[0]
    return Phase(seconds=round(span, 2), loop_hz=(last[1] - first[1]) / span if span > 0 else float("nan"),
                 tick_ms_p50=_pct(ticks, 0.5), tick_ms_p95=_pct(ticks, 0.95), tick_ms_max=max(ticks, default=0.0),
                 deadline_misses=last[2] - first[2], samples=len(ticks))


def _print(report: TuningLoadReport) -> None:
    print(f"tuning: live loop (nominal {report.nominal_hz:g} Hz) without and with a tuning job; "
          f"load average {report.load_average_1min[0]:.1f} -> {report.load_average_1min[1]:.1f}")
    for name, p in (("no job", report.idle), ("during job", report.during_job)):
        print(f"  {name:<11} loop {p.loop_hz:5.2f} Hz, tick p50 {p.tick_ms_p50:6.1f} ms, p95 {p.tick_ms_p95:6.1f} ms, "
              f"max {p.tick_ms_max:6.1f} ms, {p.deadline_misses} deadline misses ({p.samples} samples, {p.seconds:g} s)")
    print(f"  job finished {report.job_episodes_done}/{report.job_episodes_total} episodes in the window")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``peekpass bench tuning``."""
    duration = DEFAULT_DURATION_S if args.duration is None else float(args.duration)
    if not 1.0 <= duration <= 600.0:
        raise UsageError("--duration must be between 1 and 600 seconds")
    nominal_hz = Settings().tick_hz  # the server child reads the same PEEKPASS_TICK_HZ
    port = free_port()
    extra = {"PEEKPASS_PLANNER": args.planner} if getattr(args, "planner", None) else {}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="peekpass-tuning-") as tmp, serve_child(port, Path(tmp), extra), \
            httpx.Client(base_url=f"http://{HOST}:{port}", timeout=10.0) as client:
        time.sleep(WARMUP_S)
        idle = _sample(client, duration)
        started = client.post("/api/tuning", json=JOB)
        if started.status_code != 201:
            raise UsageError(f"POST /api/tuning answered {started.status_code}: {started.text[:300]}")
        job_id = started.json()["id"]
        during = _sample(client, duration)
        job = client.get(f"/api/tuning/{job_id}").json()
        client.delete(f"/api/tuning/{job_id}")
    report = TuningLoadReport(nominal_hz, idle, during, int(job["done"]), int(job["total"]),
                              (load_before, os.getloadavg()[0]))
    if args.json:
        print(json.dumps(asdict(report), allow_nan=True))
    else:
        _print(report)
    return 0
