"""``peekpass bench load --busy N``: does the live loop keep its deadlines on a busy machine?

A robot's computer is always doing something else too. This benchmark starts
``peekpass serve`` in a child process (the simulator, the demo mission, the
default planner unless ``--planner`` names another, a throw-away data
directory, no viser) at ``BUSY_TICK_HZ`` (20 Hz), waits ``WARMUP_S``, then
starts ``N`` busy processes beside it (each a pure-Python spin loop at the
benchmark's own niceness, 0 unless the caller lowered it) and reads the stream
for ``--duration`` seconds (default ``DEFAULT_BUSY_DURATION_S``, three
minutes) with one WebSocket client, which parses every frame. It reports:

- ``ticks``: frames seen (their ``seq`` span counts the loop's ticks);
- ``deadline_misses``: ticks whose own compute time (``tick_ms``: observe to
  act) exceeded the period, and their share of the ticks (goal at ``N = 1``:
  at most ``MISS_GOAL``, 0.1 %);
- ``late_ticks``: gaps between consecutive ticks (by their ``wall`` stamps)
  over 1.5 periods;
- ``holds``: how often the robot went on hold (a frame's ``held`` turning
  from none to something), the seconds it spent held (goal: no hold) and
  each kind of hold reason (numbers folded to ``N``);
- tick p50/p95 and the stream's frame rate;
- ``degraded_ticks``: frames whose soft search was shrunk because ticks ran
  late (the frame's ``degraded``, ``app.runtime.soft_search``), and the
  deepest level seen.

The busy processes and the server are stopped at the end in every case; the
server listens on 127.0.0.1 only. Figures are wall-clock measurements: they go
in docs/BENCHMARKS.md, never in a test's assertion.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import re
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import websockets

from bench.child import HOST, WARMUP_S, free_port, serve_child
from experiments.errors import UsageError

#: The control rate the benchmark runs ``serve`` at [Hz] (issue 34: a 20 Hz loop).
BUSY_TICK_HZ = 20.0
DEFAULT_BUSY_DURATION_S = 180.0
#: Goal at one busy process: at most this share of ticks over the period.
MISS_GOAL = 0.001
#: A gap between ticks over this many periods is a late tick.
LATE_PERIODS = 1.5
MAX_BUSY = 16


def spin(until_monotonic_s: float) -> None:
    """A busy process: a pure-Python loop until ``until_monotonic_s`` (``time.monotonic``)."""
    x = 0
    while time.monotonic() < until_monotonic_s:
        for _ in range(10_000):
            x += 1


@dataclass
class Frame:
    """What the benchmark keeps of one stream frame."""

    seq: int
    wall_s: float
    tick_ms: float
    held: bool
    #: the soft search's degradation level of the tick (0: planned as set)
    degraded: int = 0


@dataclass
class BusyReport:
    """Figures of one ``--busy`` run; ``passed`` holds each goal's verdict (at ``busy = 1``)."""

    busy: int
    duration_s: float
    tick_hz: float
    ticks: int
    frames: int
    deadline_misses: int
    miss_fraction: float
    late_ticks: int
    holds: int
    held_s: float
    tick_ms_p50: float
    tick_ms_p95: float
    tick_ms_max: float
    stream_hz: float
    degraded_ticks: int = 0
    degraded_max_level: int = 0
    hold_reasons: list[str] = field(default_factory=list)
    error: str = ""
    passed: dict[str, bool] = field(default_factory=dict)


def summarise(frames: list[Frame], held_reasons: list[str], busy: int, duration_s: float,
              tick_hz: float, error: str = "") -> BusyReport:
    """The report of the frames one client read (pure: tests feed it frames)."""
    period_ms = 1e3 / tick_hz
    ticks = frames[-1].seq - frames[0].seq + 1 if frames else 0
    tick_ms = np.array([f.tick_ms for f in frames], dtype=float)
    misses = int(np.sum(tick_ms > period_ms))
    walls = np.array([f.wall_s for f in frames], dtype=float)
    seqs = np.array([f.seq for f in frames], dtype=int)
    gaps_ms = np.diff(walls) * 1e3 / np.maximum(np.diff(seqs), 1) if len(frames) > 1 else np.zeros(0)
    late = int(np.sum(gaps_ms > LATE_PERIODS * period_ms))
    holds, held_s = 0, 0.0
    for before, after in zip(frames, frames[1:], strict=False):
        if after.held and not before.held:
            holds += 1
        if before.held:
            held_s += after.wall_s - before.wall_s
    if frames and frames[0].held:
        holds += 1
    span = walls[-1] - walls[0] if len(frames) > 1 else 0.0

    def pct(q: float) -> float:
        return round(float(np.percentile(tick_ms, q)), 3) if len(tick_ms) else float("nan")

    report = BusyReport(
        busy=busy, duration_s=duration_s, tick_hz=tick_hz, ticks=ticks, frames=len(frames),
        deadline_misses=misses, miss_fraction=round(misses / max(len(frames), 1), 6), late_ticks=late,
        holds=holds, held_s=round(held_s, 3), tick_ms_p50=pct(50), tick_ms_p95=pct(95),
        tick_ms_max=round(float(tick_ms.max()), 3) if len(tick_ms) else float("nan"),
        stream_hz=round((len(frames) - 1) / span, 3) if span > 0 else 0.0,
        degraded_ticks=sum(1 for f in frames if f.degraded),
        degraded_max_level=max((f.degraded for f in frames), default=0),
        hold_reasons=held_reasons, error=error,
    )
    if busy == 1:
        report.passed = {"no_hold": holds == 0, "misses": report.miss_fraction <= MISS_GOAL}
    return report


async def read_stream(ws_url: str, duration_s: float) -> tuple[list[Frame], list[str], str]:
    """Every frame of ``/ws/stream`` for ``duration_s``: the frames, distinct hold reasons, an error."""
    frames: list[Frame] = []
    reasons: list[str] = []
    until = time.monotonic() + duration_s
    try:
        async with websockets.connect(ws_url, max_size=None, open_timeout=10.0, ping_interval=None) as ws:
            while (left := until - time.monotonic()) > 0:
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=left)
                except TimeoutError:
                    break
                msg: dict[str, Any] = json.loads(text)
                if msg.get("type") != "frame":
                    continue
                held = msg.get("held")
                reason = re.sub(r"\d+", "N", str(held.get("reason") or "")) if held else ""
                if reason and reason not in reasons:  # counts and times folded: one line per kind
                    reasons.append(reason)
                degraded = msg.get("degraded")
                frames.append(Frame(int(msg["seq"]), float(msg["wall"]), float(msg.get("tick_ms") or 0.0),
                                    bool(held), int(degraded["level"]) if degraded else 0))
    except Exception as exc:  # noqa: BLE001 - reported, the figures so far still count
        return frames, reasons, f"{type(exc).__name__}: {exc}"
    return frames, reasons, ""


def measure(busy: int, duration_s: float, planner: str | None = None) -> BusyReport:
    """Serve at ``BUSY_TICK_HZ`` with ``busy`` spin processes beside it for ``duration_s``."""
    port = free_port()
    extra = {"PEEKPASS_TICK_HZ": f"{BUSY_TICK_HZ:g}"}
    if planner:
        extra["PEEKPASS_PLANNER"] = planner
    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="peekpass-busy-") as tmp, serve_child(port, Path(tmp), extra):
        time.sleep(WARMUP_S)
        until = time.monotonic() + duration_s + 1.0
        spinners = [ctx.Process(target=spin, args=(until,), daemon=True) for _ in range(busy)]
        for p in spinners:
            p.start()
        try:
            frames, reasons, error = asyncio.run(read_stream(f"ws://{HOST}:{port}/ws/stream", duration_s))
        finally:
            for p in spinners:
                p.terminate()
            for p in spinners:
                p.join(timeout=5.0)
    return summarise(frames, reasons, busy, duration_s, BUSY_TICK_HZ, error)


def _print(r: BusyReport) -> None:
    ok = {True: "ok", False: "MISSED"}
    p = r.passed
    print(f"peekpass bench load --busy {r.busy}: serve at {r.tick_hz:g} Hz for {r.duration_s:g} s "
          f"beside {r.busy} busy process(es)")
    print(f"  ticks          {r.ticks} ({r.frames} frames read, stream {r.stream_hz:.1f} Hz)")
    miss = f"  deadline miss  {r.deadline_misses} ({100 * r.miss_fraction:.2f} %; goal <= {100 * MISS_GOAL:g} % at 1)"
    print(miss + (f" {ok[p['misses']]}" if "misses" in p else ""))
    print(f"  late ticks     {r.late_ticks} (gap over {LATE_PERIODS:g} periods)")
    hold = f"  holds          {r.holds} ({r.held_s:.1f} s held)"
    print(hold + (f" {ok[p['no_hold']]}" if "no_hold" in p else ""))
    for reason in r.hold_reasons:
        print(f"    held: {reason}")
    print(f"  tick           {r.tick_ms_p50:.1f} ms median, {r.tick_ms_p95:.1f} ms p95, {r.tick_ms_max:.1f} ms max")
    print(f"  degraded       {r.degraded_ticks} ticks planned with a smaller soft search "
          f"(deepest level {r.degraded_max_level})")
    if r.error:
        print(f"  error: {r.error}")


def run(args: argparse.Namespace) -> int:
    """``peekpass bench load --busy N``; exit code 1 when a goal is missed (goals are stated at N = 1)."""
    busy = int(args.busy)
    if not 0 <= busy <= MAX_BUSY:
        raise UsageError(f"--busy must be between 0 and {MAX_BUSY}")
    duration = DEFAULT_BUSY_DURATION_S if args.duration is None else float(args.duration)
    if not 1.0 <= duration <= 600.0:
        raise UsageError("--duration must be between 1 and 600 seconds")
    report = measure(busy, duration, getattr(args, "planner", None))
    if args.json:
        print(json.dumps(asdict(report), allow_nan=True))
    else:
        _print(report)
    return 0 if all(report.passed.values()) and not report.error else 1
