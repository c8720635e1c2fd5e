"""``peekpass bench load``: the whole server under sustained client load, loopback only.

The peek-and-pass planner of Sharma & How ("Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways") must keep
its control rate while people watch and operate it. This benchmark starts
``peekpass serve`` itself in a child process on a free 127.0.0.1 port (the
simulator, the demo mission, the default planner unless ``--planner`` names
another, a throw-away data directory, no viser), measures
the loop with no clients, then runs for ``--duration`` seconds (default 60):

- ``STREAM_CLIENTS`` (20) WebSocket clients reading ``/ws/stream``;
- ``REST_RPS`` (50) REST requests per second on an open-loop schedule (each
  request leaves on time whether or not earlier ones have answered, so a slow
  server cannot hide its latency): mostly ``GET /api/state``, plus params,
  health, missions, run history and a small ``PATCH /api/params``.

It reports the loop rate against its nominal rate (target >= 95 %), REST
latency (target p99 <= 50 ms), per-client frame rate and latency, and the
server's resident memory growth between the end of warm-up and the end of the
run (bound: ``MEMORY_BOUND_MIB``). The child process is stopped at the end in
every case; nothing listens beyond loopback and nothing runs past the run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import random
import re
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import websockets

from app.settings import Settings
from bench.child import HOST, WARMUP_S, free_port, rss_mib, serve_child
from experiments.errors import UsageError

STREAM_CLIENTS = 20
REST_RPS = 50.0
DEFAULT_DURATION_S = 60.0
LOOP_RATE_TARGET = 0.95
REST_P99_TARGET_MS = 50.0
MEMORY_BOUND_MIB = 32.0
"""Allowed resident-memory growth of the server over the loaded run [MiB]."""

#: (weight, method, path, json body) of the REST mix
REST_MIX: tuple[tuple[float, str, str, Any], ...] = (
    (0.60, "GET", "/api/state", None),
    (0.10, "GET", "/api/params", None),
    (0.10, "GET", "/api/health", None),
    (0.08, "GET", "/api/missions", None),
    (0.07, "GET", "/api/runs?limit=20", None),
    (0.05, "PATCH", "/api/params", "current"),
)
"""The PATCH sets one of the planner's own numeric parameters to its current value:
validation, the runtime lock and a version bump, without changing how the robot drives."""


@dataclass
class StreamStats:
    """What one stream client saw."""

    frames: int = 0
    grids: int = 0
    bytes: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    first_s: float = 0.0
    last_s: float = 0.0
    error: str = ""
    ticks: list[tuple[int, float, float]] | None = None
    """``(seq, wall [s], tick_ms)`` of every frame; collected by one client only (None: not this one)."""

    @property
    def rate_hz(self) -> float:
        span = self.last_s - self.first_s
        return (self.frames - 1) / span if self.frames > 1 and span > 0 else 0.0


@dataclass
class LoadReport:
    """Figures of one run; ``passed`` holds each target's verdict."""

    duration_s: float
    stream_clients: int
    rest_rps_target: float
    nominal_hz: float
    idle_loop_hz: float
    loaded_loop_hz: float
    loop_ratio: float
    rest_sent: int
    rest_failed: int
    rest_p50_ms: float
    rest_p95_ms: float
    rest_p99_ms: float
    rest_max_ms: float
    rest_p99_by_route_ms: dict[str, float]
    stream_min_frames: int
    stream_min_hz: float
    stream_median_hz: float
    stream_latency_p95_ms: float
    stream_errors: int
    mean_message_bytes: float
    errors: list[str]
    rss_start_mib: float
    rss_end_mib: float
    rss_growth_mib: float
    rss_second_half_growth_mib: float
    memory_bound_mib: float
    tick_ms_p50: float = float("nan")
    """The loop's own compute time per tick (observe .. act, ``Snapshot.tick_ms``), median [ms]."""
    tick_ms_p95: float = float("nan")
    period_jitter_ms: float = float("nan")
    """Standard deviation of the time between consecutive ticks' publication [ms]."""
    period_p95_ms: float = float("nan")
    passed: dict[str, bool] = field(default_factory=dict)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


#: the start of a frame message: ``{"type": "frame", "seq": N, "wall": T, ...`` (see recording.frames);
#: the clients read only this, so their own CPU use does not distort the figures
_FRAME_HEAD = re.compile(r'\{"type": ?"frame", ?"seq": ?(\d+), ?"wall": ?([0-9.eE+-]+)')
_TICK_MS = re.compile(r'"tick_ms": ?([0-9.eE+-]+)')


async def _stream_client(url: str, stats: StreamStats, until: float) -> None:
    try:
        async with websockets.connect(url, max_size=None, open_timeout=10.0,
                                      ping_interval=None) as ws:
            while (left := until - time.monotonic()) > 0:
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=left)
                except TimeoutError:
                    break
                now = time.time()
                stats.bytes += len(text)
                head = _FRAME_HEAD.match(text if isinstance(text, str) else text.decode())
                if head is None:
                    stats.grids += 1
                    continue
                if stats.frames == 0:
                    stats.first_s = now
                stats.last_s = now
                stats.frames += 1
                stats.latencies_ms.append((now - float(head.group(2))) * 1e3)
                if stats.ticks is not None:
                    tick = _TICK_MS.search(text if isinstance(text, str) else text.decode())
                    stats.ticks.append((int(head.group(1)), float(head.group(2)),
                                        float(tick.group(1)) if tick else float("nan")))
    except Exception as exc:  # noqa: BLE001 - counted and reported, the run goes on
        stats.error = f"{type(exc).__name__}: {exc}"


async def _patch_body(client: httpx.AsyncClient) -> dict[str, Any] | None:
    """``{name: current value}`` of the first numeric planner parameter (None: none)."""
    params = (await client.get("/api/params")).json().get("params", {})
    for name, value in sorted(params.items()):
        if isinstance(value, int | float) and not isinstance(value, bool):
            return {name: value}
    return None


async def _rest_load(base: str, rps: float, until: float, latencies: list[tuple[str, float]],
                     failures: list[str], seqs: list[tuple[float, int]]) -> int:
    rng = random.Random(0)
    weights = [w for w, *_ in REST_MIX]
    limits = httpx.Limits(max_connections=64, max_keepalive_connections=32)
    sent = 0
    async with httpx.AsyncClient(base_url=base, timeout=5.0, limits=limits) as client:
        patch = await _patch_body(client)
        pending: set[asyncio.Task[None]] = set()

        async def one(method: str, path: str) -> None:
            t0 = time.perf_counter()
            try:
                body = patch if method == "PATCH" else None
                response = await client.request(method, path, json=body)
                latencies.append((f"{method} {path}", (time.perf_counter() - t0) * 1e3))
                if response.status_code >= 400:
                    failures.append(f"{method} {path}: {response.status_code}")
                elif path == "/api/state":
                    seqs.append((time.monotonic(), int(response.json()["seq"])))
            except Exception as exc:  # noqa: BLE001 - a failed request is a counted result
                failures.append(f"{method} {path}: {type(exc).__name__}")

        next_at = time.monotonic()
        while next_at < until:
            _, method, path, _ = rng.choices(REST_MIX, weights)[0]
            if method != "PATCH" or patch is not None:
                task = asyncio.create_task(one(method, path))
                pending.add(task)
                task.add_done_callback(pending.discard)
                sent += 1
            next_at += 1.0 / rps
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        if pending:
            await asyncio.wait(pending, timeout=10.0)
    return sent


def _loop_hz(seqs: list[tuple[float, int]]) -> float:
    if len(seqs) < 2:
        return float("nan")
    seqs = sorted(seqs)
    (t0, s0), (t1, s1) = seqs[0], seqs[-1]
    return (s1 - s0) / (t1 - t0) if t1 > t0 else float("nan")


async def _idle_rate(base: str, seconds: float) -> float:
    async with httpx.AsyncClient(base_url=base, timeout=5.0) as client:
        first = (time.monotonic(), int((await client.get("/api/state")).json()["seq"]))
        await asyncio.sleep(seconds)
        last = (time.monotonic(), int((await client.get("/api/state")).json()["seq"]))
    return _loop_hz([first, last])


def _rest_process(base: str, rps: float, duration_s: float, out: Any) -> None:
    """Child process: the REST load, so its latencies do not wait on the stream clients."""
    latencies: list[tuple[str, float]] = []
    failures: list[str] = []
    seqs: list[tuple[float, int]] = []
    until = time.monotonic() + duration_s
    sent = asyncio.run(_rest_load(base, rps, until, latencies, failures, seqs))
    out.put((sent, latencies, failures, seqs))


async def measure(base: str, ws_url: str, duration_s: float, clients: int, rps: float,
                  nominal_hz: float, server_pid: int | None, idle_s: float = 3.0,
                  rest_in_child: bool = True) -> LoadReport:
    """Measure a running server: idle loop rate, then ``clients`` streams plus ``rps`` REST.

    Args:
        rest_in_child: send the REST load from a child process (the benchmark); False keeps
            it in this event loop (short tests).
    """
    idle_hz = await _idle_rate(base, idle_s)
    rss0 = rss_mib(server_pid) if server_pid else float("nan")
    until = time.monotonic() + duration_s
    rss_samples: list[float] = []

    async def sample_rss() -> None:
        while server_pid and time.monotonic() < until:
            rss_samples.append(rss_mib(server_pid))
            await asyncio.sleep(min(2.0, max(0.0, until - time.monotonic())))

    sampler = asyncio.create_task(sample_rss())
    streams = [StreamStats(ticks=[] if i == 0 else None) for i in range(clients)]
    latencies: list[tuple[str, float]] = []
    failures: list[str] = []
    seqs: list[tuple[float, int]] = []
    if rest_in_child:
        ctx = multiprocessing.get_context("spawn")
        out: Any = ctx.Queue()
        child = ctx.Process(target=_rest_process, args=(base, rps, duration_s, out), daemon=True)
        child.start()
        await asyncio.gather(*(_stream_client(ws_url, s, until) for s in streams))
        sent, latencies, failures, seqs = await asyncio.to_thread(out.get, True, 60.0)
        child.join(10.0)
    else:
        rest = asyncio.create_task(_rest_load(base, rps, until, latencies, failures, seqs))
        await asyncio.gather(*(_stream_client(ws_url, s, until) for s in streams))
        sent = await rest
    sampler.cancel()
    rss1 = rss_mib(server_pid) if server_pid else float("nan")
    half = rss_samples[len(rss_samples) // 2:] + [rss1]
    loaded_hz = _loop_hz(seqs)
    all_ms = [ms for _, ms in latencies]
    by_route: dict[str, list[float]] = {}
    for route, ms in latencies:
        by_route.setdefault(route, []).append(ms)
    rates = [s.rate_hz for s in streams]
    frames = sum(s.frames + s.grids for s in streams)
    report = LoadReport(
        duration_s=duration_s, stream_clients=clients, rest_rps_target=rps,
        nominal_hz=nominal_hz, idle_loop_hz=idle_hz, loaded_loop_hz=loaded_hz,
        loop_ratio=loaded_hz / nominal_hz, rest_sent=sent, rest_failed=len(failures),
        rest_p50_ms=_pct(all_ms, 50), rest_p95_ms=_pct(all_ms, 95),
        rest_p99_ms=_pct(all_ms, 99), rest_max_ms=max(all_ms, default=float("nan")),
        rest_p99_by_route_ms={route: round(_pct(ms, 99), 1) for route, ms in sorted(by_route.items())},
        stream_min_frames=min((s.frames for s in streams), default=0),
        stream_min_hz=min(rates, default=0.0), stream_median_hz=float(np.median(rates)) if rates else 0.0,
        stream_latency_p95_ms=_pct([x for s in streams for x in s.latencies_ms], 95),
        stream_errors=sum(bool(s.error) for s in streams),
        mean_message_bytes=sum(s.bytes for s in streams) / frames if frames else 0.0,
        errors=sorted({s.error for s in streams if s.error} | set(failures))[:10],
        rss_start_mib=rss0, rss_end_mib=rss1, rss_growth_mib=rss1 - rss0,
        rss_second_half_growth_mib=half[-1] - half[0] if server_pid else float("nan"),
        memory_bound_mib=MEMORY_BOUND_MIB,
    )
    for name, value in _tick_figures(streams[0].ticks if streams else None).items():
        setattr(report, name, value)
    report.passed = {
        "loop_rate": report.loop_ratio >= LOOP_RATE_TARGET,
        "rest_p99": report.rest_p99_ms <= REST_P99_TARGET_MS,
        "memory": not report.rss_growth_mib > MEMORY_BOUND_MIB,
        "no_failures": report.rest_failed == 0 and report.stream_errors == 0,
    }
    return report


def _tick_figures(ticks: list[tuple[int, float, float]] | None) -> dict[str, float]:
    """Tick time and period jitter from one client's frames (consecutive seqs only)."""
    if not ticks:
        return {}
    ticks = sorted(ticks)
    tick_ms = [t for _, _, t in ticks if np.isfinite(t)]
    periods = [(w1 - w0) * 1e3 for (s0, w0, _), (s1, w1, _) in zip(ticks, ticks[1:], strict=False)
               if s1 == s0 + 1]
    return {"tick_ms_p50": _pct(tick_ms, 50), "tick_ms_p95": _pct(tick_ms, 95),
            "period_jitter_ms": float(np.std(periods)) if len(periods) > 1 else float("nan"),
            "period_p95_ms": _pct(periods, 95)}


def _print(report: LoadReport) -> None:
    ok = {True: "ok", False: "MISSED"}
    p = report.passed
    print(f"load: {report.stream_clients} stream clients + {report.rest_rps_target:g} REST req/s "
          f"for {report.duration_s:g} s against 127.0.0.1")
    print(f"  loop rate      {report.loaded_loop_hz:6.2f} Hz loaded, {report.idle_loop_hz:6.2f} Hz idle, "
          f"nominal {report.nominal_hz:g} Hz: {100 * report.loop_ratio:5.1f} % "
          f"(target >= {100 * LOOP_RATE_TARGET:g} %) {ok[p['loop_rate']]}")
    print(f"  REST           {report.rest_sent} sent, {report.rest_failed} failed; p50 "
          f"{report.rest_p50_ms:.1f} ms, p95 {report.rest_p95_ms:.1f} ms, p99 {report.rest_p99_ms:.1f} ms "
          f"(target <= {REST_P99_TARGET_MS:g}), max {report.rest_max_ms:.1f} ms {ok[p['rest_p99']]}")
    print(f"  stream         min {report.stream_min_hz:.1f} Hz, median {report.stream_median_hz:.1f} Hz "
          f"per client, latency p95 {report.stream_latency_p95_ms:.1f} ms, "
          f"{report.mean_message_bytes / 1024:.1f} KiB/message, {report.stream_errors} client errors")
    print("  REST p99 by route: " + ", ".join(f"{r} {v:g} ms" for r, v in
                                             report.rest_p99_by_route_ms.items()))
    for error in report.errors:
        print(f"    error: {error}")
    print(f"  tick           {report.tick_ms_p50:.1f} ms median, {report.tick_ms_p95:.1f} ms p95; "
          f"period p95 {report.period_p95_ms:.1f} ms, jitter (sd) {report.period_jitter_ms:.1f} ms")
    print(f"  server memory  {report.rss_start_mib:.1f} -> {report.rss_end_mib:.1f} MiB "
          f"(growth {report.rss_growth_mib:+.1f}, of which {report.rss_second_half_growth_mib:+.1f} in "
          f"the second half; bound {MEMORY_BOUND_MIB:g}) {ok[p['memory']]}")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``peekpass bench load``; exit code 1 when a target is missed.

    ``on``/``off`` set ``PEEKPASS_RECORD`` for one run; ``--recording compare``, twice in one go
    recording off then on, is ``bench.load_recording`` (``bench.dispatch`` routes it there).
    """
    mode = getattr(args, "recording", None) or "on"
    duration = DEFAULT_DURATION_S if args.duration is None else float(args.duration)
    if not 1.0 <= duration <= 600.0:
        raise UsageError("--duration must be between 1 and 600 seconds")
    nominal_hz = Settings().tick_hz  # the server child reads the same PEEKPASS_TICK_HZ
    port = free_port()
    extra = {"PEEKPASS_PLANNER": args.planner} if getattr(args, "planner", None) else {}
    extra["PEEKPASS_RECORD"] = "false" if mode == "off" else "true"
    with tempfile.TemporaryDirectory(prefix="peekpass-load-") as tmp, \
            serve_child(port, Path(tmp), extra) as child:
        time.sleep(WARMUP_S)
        report = asyncio.run(measure(f"http://{HOST}:{port}", f"ws://{HOST}:{port}/ws/stream",
                                     duration, STREAM_CLIENTS, REST_RPS, nominal_hz, child.pid))
    if args.json:
        print(json.dumps(asdict(report), allow_nan=True))
    else:
        _print(report)
    return 0 if all(report.passed.values()) else 1
