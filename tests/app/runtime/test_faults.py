"""Faults survived: each test injects one and checks what the robot and the operators see.

Planner exceptions and NaN output, a failing predictor, stalled and vanishing
stream clients, a simulator reset under connected clients, and a parameter
patch that lands in the middle of a tick. CAN faults (heartbeat loss, axis and
bus errors) are injected by the drive tests in ``tests/drivers``.
"""

from __future__ import annotations

import base64
import json
import math
import os
import socket
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from websockets.sync.client import connect as ws_connect

from app.runtime.loop import Runtime
from app.web.main import create_app
from bench.child import ThreadedServer
from planner.peek_pass import PeekPassPlanner
from planner.prediction.base import PredictionRequest
from planner.state import Command, Observation, PlanResult
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

TICK_HZ = 20.0


def frames_until(url: str, target_seq: int, max_messages: int = 2000,
                 timeout_s: float = 30.0) -> list[int]:
    """Seqs of the frames a fresh client receives until one reaches ``target_seq``.

    Bounded by a message count and a generous timeout (a liveness bound, not a rate).
    """
    seqs: list[int] = []
    end = time.monotonic() + timeout_s
    with ws_connect(url, open_timeout=5.0, max_size=None) as ws:
        for _ in range(max_messages):
            message = json.loads(ws.recv(timeout=max(0.1, end - time.monotonic())))
            if message["type"] == "frame":
                seqs.append(message["seq"])
                if message["seq"] >= target_seq:
                    break
    return seqs


@pytest.fixture
def live(tmp_path: Path) -> Iterator[tuple[ThreadedServer, Runtime]]:
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=TICK_HZ), backend=HallwayBackend(),
                      planner=GoalPlanner(speed_mps=0.5))
    with ThreadedServer(create_app(runtime.settings, runtime=runtime)) as server:
        wait_for(lambda: runtime.snapshot.seq >= 3, timeout_s=10.0)
        yield server, runtime


# -- planner faults ----------------------------------------------------------------


class NaNPlanner(GoalPlanner):
    """A planner that returns a non-finite command while ``broken`` is set."""

    broken = False

    def plan(self, obs: Observation) -> PlanResult:
        result = super().plan(obs)
        if self.broken:
            return PlanResult(command=Command(math.nan, 0.0), maneuver=result.maneuver,
                              candidates=result.candidates, chosen=result.chosen)
        return result


@pytest.mark.parametrize("fault", ["exception", "nan"])
def test_planner_fault_stops_the_robot_shows_the_fault_and_the_loop_goes_on(
    tmp_path: Path, fault: str
) -> None:
    backend, planner = HallwayBackend(), NaNPlanner(speed_mps=1.0)
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=TICK_HZ), backend=backend,
                      planner=planner)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.decision is not None
                 and runtime.snapshot.decision.command.v_mps > 0.2)
        if fault == "nan":
            planner.broken = True
        else:
            planner.fail = True
        wait_for(lambda: bool(client.get("/api/state").json()["faults"]))
        faults = client.get("/api/state").json()["faults"]
        assert any("non-finite" in f if fault == "nan" else "planner error" in f for f in faults)
        seq = runtime.snapshot.seq
        wait_for(lambda: runtime.snapshot.seq >= seq + 5)  # the loop keeps ticking
        assert backend.sent[-1].v_mps == 0.0 and backend.sent[-1].omega_radps == 0.0
        assert all(c.is_finite() for c in backend.sent)
        frame = json.loads(runtime.snapshot.frame)
        assert frame["faults"] and frame["command"]["v"] == 0.0
        planner.broken = planner.fail = False
        wait_for(lambda: not client.get("/api/state").json()["faults"])
        state = client.get("/api/state").json()
        assert state["on_hold"] and state["hold_reason"].startswith("fault: ")
        seq = runtime.snapshot.seq
        wait_for(lambda: runtime.snapshot.seq >= seq + 5)
        assert backend.sent[-1] == Command.stop(), "no automatic restart once the fault is gone"
        assert client.post("/api/mode", json={"mode": "auto"}).json()["on_hold"] is False
        wait_for(lambda: backend.sent[-1].v_mps > 0.2)  # resumed: it drives on its own plan


class BrokenPredictor:
    """A learned predictor that dies at inference (e.g. its accelerator went away)."""

    name = "sgan"

    def predict(self, request: PredictionRequest) -> Any:
        raise RuntimeError("inference device lost")


def test_predictor_failure_falls_back_to_constant_velocity_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import planner.peek_pass as peek_pass

    real_factory = peek_pass.make_predictor
    monkeypatch.setattr(peek_pass, "make_predictor",
                        lambda name: BrokenPredictor() if name == "sgan" else real_factory(name))
    backend = HallwayBackend(human_x_m=4.0)
    planner = PeekPassPlanner()
    planner.set_params(planner.params.with_changes({"predictor": "sgan"}))  # the operator picks the learned predictor
    # a 2 Hz loop: its 0.5 s deadline leaves a loaded machine room for the real planner's ticks
    runtime = Runtime(fast_settings(data_dir=tmp_path, realtime=False, demo=True, tick_hz=2.0),
                      backend=backend, planner=planner)
    runtime.missions.add(15.0, 0.0, 0.5)
    snaps = [runtime.tick() for _ in range(4)]
    last = snaps[-1]
    assert last.obs is not None and last.obs.tracks, "the human must be seen for a prediction"
    assert last.predictor == "cv"
    assert "predictor fallback" in last.plan.reason and "inference device lost" in last.plan.reason
    assert not any("planner" in f for f in last.faults)
    assert last.plan.command.is_finite()
    assert last.plan.candidates and last.plan.predicted_W is not None
    assert np.asarray(last.plan.predicted_W).shape[0] == len(last.obs.tracks)
    frame = json.loads(last.frame)
    assert frame["predictor"] == "cv" and "predictor fallback" in frame["reason"]


# -- stream clients that misbehave ---------------------------------------------------


def raw_ws(port: int, rcvbuf: int | None = None) -> socket.socket:
    """A WebSocket opened by hand on /ws/stream (handshake only; reading is up to the caller)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    if rcvbuf is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        f"GET /ws/stream HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        .encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = sock.recv(1)
        if not chunk:
            raise ConnectionError("handshake refused")
        head += chunk
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def reset_close(sock: socket.socket) -> None:
    """Close with a TCP reset, as a client that vanishes does."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    sock.close()


def count_frames(url: str, seconds: float) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    end = time.monotonic() + seconds
    with ws_connect(url, open_timeout=5.0, max_size=None) as ws:
        while (left := end - time.monotonic()) > 0:
            try:
                out.append(json.loads(ws.recv(timeout=left)))
            except TimeoutError:
                break
    return out


#: ticks the loop and a healthy client must get through while others misbehave
TICKS = 40


def test_a_stalled_client_blocks_neither_the_loop_nor_other_clients(
    live: tuple[ThreadedServer, Runtime],
) -> None:
    server, runtime = live
    baseline = len(runtime._subscribers)
    stalled = [raw_ws(server.port, rcvbuf=2048) for _ in range(3)]  # they never read
    try:
        start_seq = runtime.snapshot.seq
        seqs = frames_until(server.ws_url, start_seq + TICKS)
        # the loop went on ticking and a healthy client followed it, frame after frame
        assert runtime.snapshot.seq >= start_seq + TICKS
        assert seqs[-1] >= start_seq + TICKS and seqs == sorted(set(seqs))
        assert len(seqs) >= TICKS // 2, f"the healthy client got only {len(seqs)} frames"
        assert httpx.get(f"{server.base_url}/api/health", timeout=10.0).status_code == 200
    finally:
        for sock in stalled:
            reset_close(sock)
    wait_for(lambda: len(runtime._subscribers) == baseline, timeout_s=5.0)
    assert runtime.running and not runtime.snapshot.faults


def test_clients_vanishing_mid_frame_or_mid_handshake_leave_no_trace(
    live: tuple[ThreadedServer, Runtime],
) -> None:
    server, runtime = live
    baseline = len(runtime._subscribers)
    seq0 = runtime.snapshot.seq
    for i in range(20):
        if i % 4 == 3:  # half a handshake, then gone
            sock = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
            sock.sendall(b"GET /ws/stream HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: webs")
            reset_close(sock)
            continue
        sock = raw_ws(server.port)
        sock.recv(64 if i % 2 else 3)  # a few bytes of the first message
        reset_close(sock) if i % 3 else sock.close()
    after = runtime.snapshot.seq
    assert after >= seq0
    seqs = frames_until(server.ws_url, after + TICKS // 2)  # the loop and the stream go on
    assert seqs[-1] >= after + TICKS // 2 and seqs == sorted(set(seqs))
    assert len(seqs) >= TICKS // 4
    wait_for(lambda: len(runtime._subscribers) == baseline, timeout_s=5.0)
    assert runtime.running and not runtime.snapshot.faults


def frames_until_set(url: str, stop: threading.Event, out: list[dict[str, Any]],
                     max_messages: int = 5000) -> None:
    """Collect messages from a fresh client until ``stop`` is set (bounded by count)."""
    with ws_connect(url, open_timeout=5.0, max_size=None) as ws:
        for _ in range(max_messages):
            if stop.is_set():
                return
            try:
                out.append(json.loads(ws.recv(timeout=1.0)))
            except TimeoutError:
                continue


def test_sim_reset_while_clients_stream(tmp_path: Path) -> None:
    from sim.backend import SimBackend

    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=10.0),
                      backend=SimBackend(scenario="hallway-25", seed=1), planner=GoalPlanner())
    with ThreadedServer(create_app(runtime.settings, runtime=runtime)) as server:
        wait_for(lambda: runtime.snapshot.seq >= 3, timeout_s=10.0)
        stop = threading.Event()
        received: list[list[dict[str, Any]]] = [[] for _ in range(3)]
        readers = [threading.Thread(target=frames_until_set, args=(server.ws_url, stop, out))
                   for out in received]
        for reader in readers:
            reader.start()

        def some_ticks() -> None:  # every reader has had the chance of several frames
            seq = runtime.snapshot.seq
            wait_for(lambda: runtime.snapshot.seq >= seq + 8, timeout_s=20.0)

        some_ticks()
        for body in ({"scenario": "hallway-50", "seed": 2}, {"human_speed": 1.5},
                     {"scenario": "hallway-25"}):
            response = httpx.post(f"{server.base_url}/api/sim/reset", json=body, timeout=10.0)
            assert response.status_code == 200, response.text
            some_ticks()
        stop.set()
        for reader in readers:
            reader.join(10.0)
        assert runtime.running and not runtime.snapshot.faults
    for messages in received:
        frames = [m for m in messages if m["type"] == "frame"]
        seqs = [f["seq"] for f in frames]
        assert seqs == sorted(set(seqs)), "frames in order, none twice"
        # the client kept receiving across every reset: the scenarios in the order they ran
        order = [f["scenario"] for i, f in enumerate(frames)
                 if i == 0 or f["scenario"] != frames[i - 1]["scenario"]]
        assert order == ["hallway-25", "hallway-50", "hallway-25"], order
        assert frames[-1]["scenario"] == "hallway-25" and len(frames) >= 4
        shapes = {(g["rows"], g["cols"]) for g in messages if g["type"] == "grid"}
        assert len(shapes) >= 2, "the grid is resent when the hallway changes"


# -- parameters during a tick -----------------------------------------------------------


class SlowPlanner(GoalPlanner):
    """Takes ``delay_s`` per plan; like the real planner it reads its (frozen) params once.

    ``seen`` holds, per plan, the set it planned with and the set in effect when it ended.
    """

    def __init__(self, delay_s: float) -> None:
        super().__init__()
        self.delay_s = delay_s
        self.seen: list[tuple[tuple[float, float], tuple[float, float]]] = []
        self.planning = threading.Event()

    def plan(self, obs: Observation) -> PlanResult:
        params = self.params
        self.planning.set()
        time.sleep(self.delay_s)
        result = super().plan(obs)
        self.seen.append(((params.alpha_peek, params.eps_peek),
                          (self.params.alpha_peek, self.params.eps_peek)))
        self.planning.clear()
        return result


def test_params_patched_during_a_tick_apply_together_on_the_next(tmp_path: Path) -> None:
    planner = SlowPlanner(delay_s=0.25)
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=2.0), backend=HallwayBackend(),
                      planner=planner)
    old, new = (0.3, 0.1), (0.8, 0.4)
    mixed: list[tuple[float, float]] = []
    watching = threading.Event()

    def watch() -> None:  # reads the live set as fast as it can while the patch lands
        while watching.is_set():
            current = planner.params
            pair = (current.alpha_peek, current.eps_peek)
            if pair not in (old, new):
                mixed.append(pair)
            time.sleep(0.0002)

    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        version = client.get("/api/params").json()["version"]  # (also warms the thread pool)
        # the first plan waits for start-up (the governor's fail-safe kernels compile on a cold cache)
        wait_for(lambda: len(planner.seen) >= 1 and not planner.planning.is_set(), timeout_s=30.0)
        assert planner.planning.wait(3.0)  # a plan has just begun: 0.25 s to land the patch
        in_flight = len(planner.seen)  # index of the plan now running
        watching.set()
        watcher = threading.Thread(target=watch)
        watcher.start()
        response = client.patch("/api/params", json={"alpha_peek": new[0], "eps_peek": new[1]})
        still_planning = planner.planning.is_set()
        finished_plans = len(planner.seen)
        watching.clear()
        watcher.join()
        assert response.status_code == 200 and response.json()["version"] == version + 1
        wait_for(lambda: len(planner.seen) >= in_flight + 2, timeout_s=5.0)
    # the patch was answered while the plan it landed in was still running (it did not wait)
    assert still_planning and finished_plans == in_flight
    assert planner.seen[in_flight] == (old, new), "the plan in flight kept the set it began with"
    assert planner.seen[in_flight + 1][0] == new, "the next plan used the whole new set"
    assert all(used in (old, new) for used, _ in planner.seen)
    assert not mixed, f"half-applied parameter sets seen: {mixed[:3]}"
