"""``peekpass bench stream``: the live stream and REST under load.

Runs the dashboard app (simulator backend, the peek-and-pass planner of Sharma
& How's "Look Before You Leap" unless ``--planner`` says otherwise) on a free
127.0.0.1 port, connects 4 WebSocket clients to ``/ws/stream`` and polls
``GET /api/state`` while the control loop runs. Reports per-client frame rate,
publish-to-client frame latency (the snapshot's publish time to its arrival at
the client, same clock) and the server's share of it (publish to the frame
handed to the socket, ``server_send_ms``), mean frame and grid message sizes, REST latency, and
the loop's own rate and tick time, the planner's deadline misses (ticks
whose planning overran the period) and the ticks spent in a deadline fault,
and the server process's CPU time per tick
(loop, encoding, web server; a planner process is not included), which
contention on a shared machine does not inflate the way it inflates latency.

It also weighs the grid's encoding on the grids of the run (``grid_encodings``:
the base64 PNG in JSON that is sent, the same PNG as a binary message, and a
PNG of the XOR with the previous grid, a delta) and the frame's bytes after the
per-message deflate that the WebSocket connections negotiate.

Targets (issue 20): with the loop at 20 Hz, which the bench sets unless
``PEEKPASS_TICK_HZ`` is given (the server's default is still 10 Hz), >= 20
frames/s per client, publish-to-client latency p95 <= 30 ms, REST p99 <= 25 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import re
import socket
import sys
import threading
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import httpx
import numpy as np
import uvicorn
import websockets

from app.runtime.loop import Runtime
from app.settings import Settings, env_name
from app.web.main import create_app
from app.web.server import GIL_SWITCH_INTERVAL_S
from recording.convert import decode_grid_png
from recording.frames import encode_png_rgb
from recording.snapshot import Snapshot

CLIENTS = 4
DEFAULT_DURATION_S = 10.0
STATE_POLL_HZ = 20.0
#: frames kept to measure their deflated size (every n-th tick)
DEFLATE_SAMPLE_EVERY = 10
#: the loop rate the bench runs at unless ``PEEKPASS_TICK_HZ`` says otherwise [Hz]
TARGET_TICK_HZ = 20.0
#: target frames per second per client, latency p95 [ms], REST p99 [ms]
TARGET_CLIENT_HZ = 20.0
TARGET_LATENCY_P95_MS = 30.0
TARGET_STATE_P99_MS = 25.0


@dataclass
class ClientStats:
    frames: int = 0
    grids: int = 0
    frame_bytes: int = 0
    grid_bytes: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    seqs: list[int] = field(default_factory=list)
    first_s: float = 0.0
    last_s: float = 0.0

    @property
    def rate_hz(self) -> float:
        """Frames per second between the first and the last frame received."""
        span = self.last_s - self.first_s
        return (self.frames - 1) / span if self.frames > 1 and span > 0 else 0.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(url: str, stats: ClientStats, until: float) -> None:
    async with websockets.connect(url, max_size=None) as ws:
        while time.monotonic() < until:
            try:
                text = await asyncio.wait_for(ws.recv(), timeout=max(0.01, until - time.monotonic()))
            except TimeoutError:
                break
            arrived = time.time()
            size = len(text)
            message = json.loads(text)
            if message["type"] == "grid":
                stats.grids += 1
                stats.grid_bytes += size
                continue
            if stats.frames == 0:
                stats.first_s = arrived
            stats.last_s = arrived
            stats.frames += 1
            stats.frame_bytes += size
            stats.latencies_ms.append((arrived - message["wall"]) * 1e3)
            stats.seqs.append(message["seq"])


async def _poll_state(base: str, until: float, out: list[float]) -> None:
    async with httpx.AsyncClient(base_url=base) as client:
        while time.monotonic() < until:
            t0 = time.perf_counter()
            r = await client.get("/api/state")
            out.append((time.perf_counter() - t0) * 1e3)
            r.raise_for_status()
            await asyncio.sleep(1.0 / STATE_POLL_HZ)


async def _measure(port: int, duration_s: float) -> tuple[list[ClientStats], list[float]]:
    until = time.monotonic() + duration_s
    stats = [ClientStats() for _ in range(CLIENTS)]
    state_ms: list[float] = []
    url = f"ws://127.0.0.1:{port}/ws/stream"
    await asyncio.gather(
        *(_client(url, s, until) for s in stats),
        _poll_state(f"http://127.0.0.1:{port}", until, state_ms),
    )
    return stats, state_ms


def _client_process(port: int, duration_s: float, out: Any) -> None:
    """Child process: the clients, so their JSON parsing does not share the server's GIL."""
    stats, state_ms = asyncio.run(_measure(port, duration_s))
    out.put(([vars(s) for s in stats], state_ms))


def grid_encodings(grids: Sequence[bytes]) -> dict[str, float]:
    """Mean bytes per grid message of three encodings, over consecutive grid messages.

    Args:
        grids: grid messages as the stream sends them (JSON with a base64 PNG), in order.

    Returns:
        ``png_base64_json`` (what is sent), ``png_base64_json_deflated`` (what
        it costs on the wire after per-message deflate), ``png_binary`` (the
        PNG as a binary message plus its JSON header without the image),
        ``xor_delta_png`` (a PNG of the XOR with the previous grid, the first
        one whole, plus the header), and ``grids``, the count.
    """
    if not grids:
        return {"grids": 0}
    sent, binary, delta = [], [], []
    previous: np.ndarray | None = None
    for message in grids:
        header, rgb = decode_grid_png(message)
        png = encode_png_rgb(rgb)
        header_bytes = len(json.dumps({**header, "png": ""}, separators=(",", ":")))
        changed = rgb if previous is None or previous.shape != rgb.shape else rgb ^ previous
        sent.append(len(message))
        binary.append(header_bytes + len(png))
        delta.append(header_bytes + len(encode_png_rgb(changed)))
        previous = rgb
    return {"grids": len(grids), "png_base64_json": round(float(np.mean(sent))),
            "png_base64_json_deflated": round(deflated_bytes(grids)),
            "png_binary": round(float(np.mean(binary))), "xor_delta_png": round(float(np.mean(delta)))}


def deflated_bytes(messages: Sequence[bytes]) -> float:
    """Mean size of ``messages`` after a raw deflate at level 6 [bytes] (a fresh context each:
    an upper bound of what permessage-deflate with context takeover sends)."""
    if not messages:
        return float("nan")
    sizes = []
    for message in messages:
        packer = zlib.compressobj(6, zlib.DEFLATED, -15)
        sizes.append(len(packer.compress(message) + packer.flush()))
    return float(np.mean(sizes))


#: the head of a frame message: its publish stamp (``StreamFrame`` puts type, seq and wall first)
_FRAME_HEAD = re.compile(r'^\{"type":"frame","seq":\d+,"wall":([0-9.eE+-]+)')


class SendTimer:
    """ASGI middleware: for each frame the server sends on a WebSocket, the time from its
    publish stamp to the moment the server handed it to the socket [ms], in ``sent_ms``.

    This is the server's share of the publish-to-client latency; the rest is
    the network and the client process getting a core.
    """

    def __init__(self, app: Any) -> None:
        self.app = app
        self.sent_ms: list[float] = []

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "websocket":
            await self.app(scope, receive, send)
            return

        async def timed_send(message: Any) -> None:
            await send(message)
            head = _FRAME_HEAD.match(message.get("text") or "") if message["type"] == "websocket.send" else None
            if head:
                self.sent_ms.append((time.time() - float(head.group(1))) * 1e3)

        await self.app(scope, receive, timed_send)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def run(args: argparse.Namespace) -> int:
    duration = float(args.duration or DEFAULT_DURATION_S)
    overrides: dict[str, Any] = {"viser": False, "demo": True}
    if env_name("tick_hz") not in os.environ:  # the targets are for the 20 Hz loop
        overrides["tick_hz"] = TARGET_TICK_HZ
    sys.setswitchinterval(getattr(args, "switch_interval", None) or GIL_SWITCH_INTERVAL_S)
    if args.planner:
        overrides["planner"] = args.planner
    settings = Settings(**overrides)
    runtime = Runtime(settings)
    port = _free_port()
    timer = SendTimer(create_app(settings, runtime=runtime))
    config = uvicorn.Config(timer, host="127.0.0.1", port=port,
                            log_level="warning")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30.0
    while not server.started:
        if time.monotonic() > deadline:
            raise RuntimeError("server did not start")
        time.sleep(0.05)
    time.sleep(1.0)  # warm-up: first plans, first grid
    seq0, t0, cpu0 = runtime.snapshot.seq, time.monotonic(), time.process_time()
    tick_ms: list[float] = []
    grids: list[bytes] = []
    frames_sample: list[bytes] = []

    fault_ticks: list[int] = []
    misses0 = runtime.deadlines.misses

    def collect(snap: Snapshot) -> None:
        # references only: the weighing runs after the measurement
        tick_ms.append(snap.tick_ms)
        if any("deadline" in fault for fault in snap.faults):
            fault_ticks.append(snap.seq)
        if snap.grid and (not grids or grids[-1] is not snap.grid):
            grids.append(snap.grid)
        if snap.seq % DEFLATE_SAMPLE_EVERY == 0:
            frames_sample.append(snap.frame)

    unsubscribe = runtime.subscribe(collect)
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    child = ctx.Process(target=_client_process, args=(port, duration, queue))
    try:
        child.start()
        raw, state_ms = queue.get(timeout=duration + 60.0)
        child.join(timeout=10.0)
        stats = [ClientStats(**r) for r in raw]
    finally:
        unsubscribe()
        ticks = runtime.snapshot.seq - seq0
        loop_hz = ticks / (time.monotonic() - t0)
        cpu_ms_per_tick = (time.process_time() - cpu0) * 1e3 / max(ticks, 1)
        server.should_exit = True
        thread.join(timeout=10.0)

    rates = [s.rate_hz for s in stats]
    latencies = [v for s in stats for v in s.latencies_ms]
    frames = sum(s.frames for s in stats)
    grid_count = sum(s.grids for s in stats)
    skipped = [int(np.sum(np.diff(s.seqs) - 1)) if len(s.seqs) > 1 else 0 for s in stats]
    client_hz_min = min(rates)
    latency_p95 = _pct(latencies, 95)
    state_p99 = _pct(state_ms, 99)
    result: dict[str, Any] = {
        "planner": runtime.planner_name,
        "duration_s": duration,
        "clients": CLIENTS,
        "tick_hz": settings.tick_hz,
        "loop_hz": round(loop_hz, 2),
        "tick_ms_median": round(_pct(tick_ms, 50), 2),
        "tick_ms_p95": round(_pct(tick_ms, 95), 2),
        "server_cpu_ms_per_tick": round(cpu_ms_per_tick, 2),
        "deadline_misses": runtime.deadlines.misses - misses0,
        "deadline_fault_ticks": len(fault_ticks),
        "client_hz": [round(r, 2) for r in rates],
        "client_hz_min": round(client_hz_min, 2),
        "frames_skipped": skipped,
        "latency_ms_median": round(_pct(latencies, 50), 2),
        "latency_ms_p95": round(latency_p95, 2),
        "server_send_ms_median": round(_pct(timer.sent_ms, 50), 2),
        "server_send_ms_p95": round(_pct(timer.sent_ms, 95), 2),
        "frame_bytes_mean": round(sum(s.frame_bytes for s in stats) / max(frames, 1)),
        "frame_deflated_bytes_mean": round(deflated_bytes(frames_sample)),
        "grid_bytes_mean": round(sum(s.grid_bytes for s in stats) / max(grid_count, 1)),
        "grids_per_client_s": round(grid_count / CLIENTS / duration, 2),
        "grid_encodings": grid_encodings(grids),
        "state_requests": len(state_ms),
        "state_ms_median": round(_pct(state_ms, 50), 2),
        "state_ms_p99": round(state_p99, 2),
    }
    result["targets_met"] = {
        f"client_hz>={TARGET_CLIENT_HZ:g}": client_hz_min >= TARGET_CLIENT_HZ,
        f"latency_p95<={TARGET_LATENCY_P95_MS:g}ms": latency_p95 <= TARGET_LATENCY_P95_MS,
        f"state_p99<={TARGET_STATE_P99_MS:g}ms": state_p99 <= TARGET_STATE_P99_MS,
    }
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>22}: {value}")
    return 0
