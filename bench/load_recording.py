"""``peekpass bench load --recording compare``: the load benchmark with mission recording off, then on.

``--repeats N`` alternates off and on N times and compares the medians.

Both halves run in one invocation against a fresh ``peekpass serve`` child
each (``bench.load.serve_child``; the demo mission, so the server
records it when recording is on), under the same stream and REST load for
``--duration`` seconds. Reported per half: loop rate, the loop's tick time
(median, p95), the period between published ticks (p95, jitter as standard
deviation); for the recording half also the recorded bytes per minute of
recorded time (read back from the closed files with ``recording.reader``).
The issue's bound: tick time p95 and jitter with recording within 5 % of
without (``passed``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from app.settings import Settings
from app.web.recordings import RECORDINGS_DIR
from bench.child import HOST, WARMUP_S, free_port, serve_child
from bench.load import DEFAULT_DURATION_S, REST_RPS, STREAM_CLIENTS, LoadReport, measure
from experiments.errors import UsageError
from recording import channels as topics
from recording.reader import read_recording

#: allowed growth of tick p95 and jitter with recording on [fraction]
BOUND = 0.05


def recorded_rate(folder: Path) -> dict[str, float]:
    """Bytes, recorded seconds and MB per recorded minute of the ``*.mcap`` files in ``folder``."""
    total_bytes, total_s, ticks, truncated = 0, 0.0, 0, 0
    for path in sorted(folder.glob("*.mcap")):
        rec = read_recording(path)
        times = [t for t, _ in rec.messages.get(topics.PLAN.name, [])]
        total_bytes += path.stat().st_size
        ticks += len(times)
        truncated += int(rec.truncated)
        if len(times) > 1:
            total_s += (times[-1] - times[0]) / 1e9
    return {"bytes": float(total_bytes), "recorded_s": total_s, "ticks": float(ticks),
            "truncated_files": float(truncated),
            "mb_per_min": total_bytes / 1e6 / (total_s / 60.0) if total_s > 0 else float("nan")}


def _half(record: bool, duration_s: float, nominal_hz: float, extra: dict[str, str]) -> tuple[LoadReport, dict[str, float]]:
    port = free_port()
    with tempfile.TemporaryDirectory(prefix="peekpass-load-rec-") as tmp:
        env = {**extra, "PEEKPASS_RECORD": "true" if record else "false"}
        with serve_child(port, Path(tmp), env) as child:
            time.sleep(WARMUP_S)
            report = asyncio.run(measure(f"http://{HOST}:{port}", f"ws://{HOST}:{port}/ws/stream",
                                         duration_s, STREAM_CLIENTS, REST_RPS, nominal_hz, child.pid))
        size = recorded_rate(Path(tmp) / RECORDINGS_DIR) if record else {}
    return report, size


#: the figures compared, medians over the repeats
FIGURES = ("loaded_loop_hz", "tick_ms_p50", "tick_ms_p95", "period_p95_ms", "period_jitter_ms", "rest_p99_ms")


def _median_report(reports: list[LoadReport]) -> LoadReport:
    """The first report with each compared figure replaced by its median over ``reports``."""
    import statistics
    from dataclasses import replace

    out = replace(reports[0])
    for k in FIGURES:
        setattr(out, k, float(statistics.median(getattr(r, k) for r in reports)))
    return out


def _ratio(on: float, off: float) -> float:
    return on / off if off > 0 else float("nan")


def run(args: argparse.Namespace) -> int:
    """Both halves; exit code 1 when recording grows tick p95 or jitter past ``BOUND``."""
    duration = DEFAULT_DURATION_S if args.duration is None else float(args.duration)
    if not 1.0 <= duration <= 600.0:
        raise UsageError("--duration must be between 1 and 600 seconds")
    nominal_hz = Settings().tick_hz  # the server child reads the same PEEKPASS_TICK_HZ
    extra = {"PEEKPASS_PLANNER": args.planner} if getattr(args, "planner", None) else {}
    repeats = max(1, int(getattr(args, "repeats", None) or 1))
    offs: list[LoadReport] = []
    ons: list[LoadReport] = []
    sizes: list[dict[str, float]] = []
    for _ in range(repeats):  # off, on, off, on, ...: slow drifts of the machine hit both alike
        offs.append(_half(False, duration, nominal_hz, extra)[0])
        report, size = _half(True, duration, nominal_hz, extra)
        ons.append(report)
        sizes.append(size)
    off, on = _median_report(offs), _median_report(ons)
    size = {k: float(sum(s[k] for s in sizes)) for k in ("bytes", "recorded_s", "ticks", "truncated_files")}
    size["mb_per_min"] = size["bytes"] / 1e6 / (size["recorded_s"] / 60.0) if size["recorded_s"] > 0 else float("nan")
    ratios = {"tick_ms_p95": _ratio(on.tick_ms_p95, off.tick_ms_p95),
              "period_jitter_ms": _ratio(on.period_jitter_ms, off.period_jitter_ms),
              "loop_hz": _ratio(on.loaded_loop_hz, off.loaded_loop_hz)}
    passed = {"tick_p95_within_5pct": ratios["tick_ms_p95"] <= 1 + BOUND,
              "jitter_within_5pct": ratios["period_jitter_ms"] <= 1 + BOUND}
    result: dict[str, Any] = {"duration_s": duration, "repeats": repeats, "off": asdict(off), "on": asdict(on),
                              "recording": size, "ratio_on_off": ratios, "passed": passed}
    if args.json:
        print(json.dumps(result, allow_nan=True))
    else:
        print(f"load with recording off, then on ({repeats}x, medians): {STREAM_CLIENTS} stream clients "
              f"+ {REST_RPS:g} REST req/s for {duration:g} s each, 127.0.0.1")
        print(f"  {'':22s} {'off':>9s} {'on':>9s} {'on/off':>7s}")
        for label, key in (("loop rate [Hz]", "loaded_loop_hz"), ("tick median [ms]", "tick_ms_p50"),
                           ("tick p95 [ms]", "tick_ms_p95"), ("period p95 [ms]", "period_p95_ms"),
                           ("period jitter sd [ms]", "period_jitter_ms"), ("REST p99 [ms]", "rest_p99_ms")):
            a, b = getattr(off, key), getattr(on, key)
            print(f"  {label:22s} {a:9.2f} {b:9.2f} {_ratio(b, a):7.3f}")
        print(f"  recorded: {size.get('ticks', 0):.0f} ticks in {size.get('recorded_s', 0):.1f} s, "
              f"{size.get('bytes', 0) / 1e6:.2f} MB = {size.get('mb_per_min', float('nan')):.2f} MB per minute")
        print("  " + ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in passed.items()))
    return 0 if all(passed.values()) else 1
