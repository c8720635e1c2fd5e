"""The HTTP server's limits under attack: slowloris, oversized bodies, unfinished WebSocket messages.

Every test runs the server ``peekpass serve`` runs (``app.web.http_guard``) on
127.0.0.1 and asserts counts and outcomes: which connections were refused,
which were closed, whether the robot stopped. No rates, no latencies.
"""

from __future__ import annotations

import json
import resource
import socket
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as ws_connect

from app.runtime.loop import Runtime
from app.web.http_guard import FD_RESERVE, MAX_BODY_BYTES, MAX_WS_MESSAGE_BYTES, connection_cap
from app.web.main import create_app
from bench.child import ThreadedServer
from planner.state import Command
from tests.app.attacks import (
    SlowlorisChild,
    server_closed,
    slowloris,
    start_connect_flood,
)
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

#: Their bounds are wall-clock times: `make test` runs this file alone, after the parallel tests.
pytestmark = pytest.mark.serial

@contextmanager
def serving(tmp_path: Path, **overrides: Any) -> Iterator[tuple[ThreadedServer, Runtime, Any]]:
    settings = fast_settings(data_dir=tmp_path, **overrides)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner())
    app = create_app(settings, runtime=runtime)
    with ThreadedServer(app) as server:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        yield server, runtime, app


RESET = b"<connection reset>"


def raw_request(port: int, request: bytes) -> bytes:
    """Send ``request``, read until the server closes; ``RESET`` if it resets the connection."""
    with socket.create_connection(("127.0.0.1", port), timeout=5.0) as sock:
        chunks = []
        try:
            sock.sendall(request)
            while chunk := sock.recv(65536):
                chunks.append(chunk)
        except ConnectionResetError:
            return b"".join(chunks) or RESET
    return b"".join(chunks)


def need_fds(n: int) -> None:
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and soft < n:
        pytest.skip(f"needs {n} file descriptors, the limit is {soft}")


# -- item 2: the e-stop cannot be starved -------------------------------------------------


def estop_through(port: int, path: str) -> tuple[bytes, float]:
    """``POST path`` on ``port``: the answer and the seconds from connecting to the answer."""
    start = time.monotonic()
    answer = raw_request(port, f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n"
                               "Connection: close\r\n\r\n".encode())
    return answer, time.monotonic() - start


def test_both_doors_stop_the_robot_under_both_attacks_at_once(tmp_path: Path) -> None:
    """Issue 29's bound: latched and a zero command sent within 0.5 s of the request, by each
    door, while ~1100 half-open connections press on the API and a connect flood on the
    reserved listener, each attacker in a process of its own as a real one is (an attacker
    thread inside the server's process once took the listener's GIL turns and cost a 1 s SYN
    retransmission). (Typically a few ms here; the margin is for a loaded machine.)"""
    n, cap = 1100, 256
    need_fds(n + cap + 512)
    with serving(tmp_path, demo=True, http_max_connections=cap, http_header_timeout_s=30.0) \
            as (server, runtime, app):
        wait_for(lambda: runtime.snapshot.decision is not None
                 and runtime.snapshot.decision.command.v_mps > 0.0)
        listener = app.state.estop_listener
        flood = start_connect_flood(listener.port, 4.0)
        with SlowlorisChild(server.port, n, 60.0) as opener:
            try:
                wait_for(lambda: opener.opened >= n // 2 or opener.done.is_set(), timeout_s=20.0)
                wait_for(lambda: listener.dropped >= 200, timeout_s=10.0)  # the flood is on
                seconds = {}
                for port, path in ((server.port, "/api/estop"), (listener.port, "/estop")):
                    runtime.reset_estop()
                    assert not runtime.governor.estopped
                    answer, seconds[path] = estop_through(port, path)
                    assert answer.startswith(b"HTTP/1.1 200"), (path, answer[:80])
                    assert runtime.governor.estopped
                    assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
                    assert seconds[path] <= 0.5, seconds
                assert flood.poll() is None  # both attacks were still on
                assert opener.done.wait(timeout=30.0) and opener.opened == n
                wait_for(lambda: opener.held() <= cap, timeout_s=10.0)  # the server closes the rest
            finally:
                flood.kill()
                flood.wait()
        assert listener.problem() == ""


def test_slowloris_cannot_hold_every_slot(tmp_path: Path) -> None:
    n, cap = 300, 64
    need_fds(n + cap + 256)
    # a long header deadline: the attack's connections stay as long as the test needs
    with serving(tmp_path, demo=True, http_max_connections=cap, http_header_timeout_s=30.0) \
            as (server, runtime, app):
        wait_for(lambda: runtime.snapshot.decision is not None
                 and runtime.snapshot.decision.command.v_mps > 0.0)  # the demo mission drives
        socks = slowloris(server.port, n)
        try:
            wait_for(lambda: sum(server_closed(s) for s in socks) >= n - cap, timeout_s=10.0)
            closed = [server_closed(s) for s in socks]
            # each newcomer past the cap evicted the oldest half-open one: the newest `cap` are held
            assert closed == [True] * (n - cap) + [False] * cap
            assert not runtime.governor.estopped
            # a real request takes the slot of the oldest half-open connection and is served
            answer, _ = estop_through(server.port, "/api/estop")
            assert answer.startswith(b"HTTP/1.1 200"), answer[:80]
            assert json.loads(answer.partition(b"\r\n\r\n")[2])["estop"] is True
            assert runtime.governor.estopped
            assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
            assert server_closed(socks[n - cap])  # the one it evicted
            runtime.reset_estop()
            seq = runtime.snapshot.seq
            listener = app.state.estop_listener
            answer = raw_request(listener.port, b"POST /estop HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            assert answer.startswith(b"HTTP/1.1 200")
            body = json.loads(answer.partition(b"\r\n\r\n")[2])
            assert body["estop"] is True and "reserved listener" in body["reason"]
            assert runtime.governor.estopped
            assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
            wait_for(lambda: runtime.snapshot.seq >= seq + 3)  # the loop ticks on, stopped
            assert runtime.snapshot.decision is not None
            assert runtime.snapshot.decision.command.v_mps == 0.0
            assert runtime.backend.robot.v_mps == 0.0  # type: ignore[attr-defined]
            assert sum(not server_closed(s) for s in socks) == cap - 1  # the rest, still held
        finally:
            for s in socks:
                s.close()


def test_unfinished_requests_are_closed_by_the_header_deadline(tmp_path: Path) -> None:
    n = 40
    with serving(tmp_path, demo=False, http_max_connections=64, http_header_timeout_s=0.5) \
            as (server, runtime, _app):
        socks = slowloris(server.port, n)
        # a request whose body never finishes, and a keep-alive client that stalls mid-request
        body = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
        body.sendall(b"POST /api/teleop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json"
                     b"\r\nContent-Length: 100\r\n\r\n{\"v\": 0.")
        keep = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
        keep.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        assert keep.recv(65536).startswith(b"HTTP/1.1 200")
        keep.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127")
        everyone = [*socks, body, keep]
        try:
            wait_for(lambda: all(server_closed(s) for s in everyone), timeout_s=15.0)
        finally:
            for s in everyone:
                s.close()
        assert raw_request(server.port, b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                        b"Connection: close\r\n\r\n").startswith(b"HTTP/1.1 200")
        assert runtime.running


def test_the_connection_cap_stays_below_the_descriptor_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(resource, "getrlimit", lambda _which: (1024, 4096))
    assert connection_cap(4096) == 1024 - FD_RESERVE
    assert connection_cap(256) == 256


# -- item 8: bodies and WebSocket messages are capped ---------------------------------------


def test_a_huge_body_is_refused_with_413_before_it_is_read(tmp_path: Path) -> None:
    with serving(tmp_path, demo=False) as (server, runtime, _app):
        before = runtime.backend.sent[-1] if runtime.backend.sent else None  # type: ignore[attr-defined]
        with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as sock:
            sock.sendall(b"POST /api/teleop HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                         b"Content-Type: application/json\r\nContent-Length: 100000000\r\n\r\n"
                         + b"{\"v\": 1.0, \"omega\": 0.0, \"pad\": \"" + b"x" * 4096)
            answer = sock.recv(65536)
        assert answer.startswith(b"HTTP/1.1 413")
        assert len(answer) < 2048
        # chunked, no length given: cut off once past the limit
        chunk = b"x" * 16384
        chunked = b"".join(b"%x\r\n%s\r\n" % (len(chunk), chunk) for _ in range(8))
        answer = raw_request(server.port, b"POST /api/teleop HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                          b"Content-Type: application/json\r\n"
                                          b"Transfer-Encoding: chunked\r\n\r\n" + chunked)
        assert answer.startswith(b"HTTP/1.1 413")
        assert runtime.governor.mode == "auto"
        after = runtime.backend.sent[-1] if runtime.backend.sent else None  # type: ignore[attr-defined]
        assert after is None or after.v_mps == 0.0 or after == before


def test_a_body_at_the_limit_is_answered_without_echoing_it(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(),
                      planner=GoalPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        big = json.dumps({"v": "1" * (MAX_BODY_BYTES - 100), "omega": 0.0})
        response = client.post("/api/teleop", content=big, headers={"Content-Type": "application/json"})
        assert response.status_code == 422
        assert len(response.content) < 2048
        assert response.json()["detail"][0]["loc"][:2] == ["body", "v"]
        assert "not echoed" in response.text
        small = client.post("/api/teleop", json={"v": "fast", "omega": 0.0})
        assert small.status_code == 422 and '"fast"' in small.text  # short inputs still echoed
        over = client.post("/api/teleop", content=b" " * (MAX_BODY_BYTES + 1),
                           headers={"Content-Type": "application/json"})
        assert over.status_code == 413


def test_an_unfinished_fragmented_message_is_capped(tmp_path: Path) -> None:
    with serving(tmp_path, demo=False) as (server, runtime, _app):
        params = runtime.params()
        stall = threading.Event()
        fragment = "z" * 16384
        sent: list[int] = []

        def fragments() -> Iterator[str]:
            for _ in range(4 * MAX_WS_MESSAGE_BYTES // len(fragment)):
                sent.append(len(fragment))
                yield fragment
            stall.wait(30.0)  # not finished before the test has looked (released below)
            yield ""

        with ws_connect(server.ws_url, max_size=None) as ws:
            def send() -> None:
                try:
                    ws.send(fragments())
                except ConnectionClosed:
                    pass

            sender = threading.Thread(target=send, daemon=True)
            sender.start()
            deadline = time.monotonic() + 10.0  # a bound on the test, not a latency check
            with pytest.raises(ConnectionClosed) as info:
                while time.monotonic() < deadline:
                    ws.recv(timeout=10.0)
            stall.set()
            sender.join(timeout=10.0)
        # the server sends 1009 and closes; with the client's fragments still unread, its
        # kernel may reset the connection before the close frame arrives
        assert info.value.rcvd is None or info.value.rcvd.code == 1009
        assert sum(sent) <= 4 * MAX_WS_MESSAGE_BYTES
        assert runtime.params() == params and runtime.running
        with ws_connect(server.ws_url) as ws:  # the next client is served as usual
            assert json.loads(ws.recv(timeout=5.0))["type"] in ("grid", "frame")


def test_serve_runs_with_these_limits(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import uvicorn

    from app.cli import main as cli_main

    configs: list[uvicorn.Config] = []
    monkeypatch.setattr(uvicorn.Server, "run", lambda self, *a, **k: configs.append(self.config))
    monkeypatch.setattr(sys, "setswitchinterval", lambda _s: None)
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("PEEKPASS_TOKEN", raising=False)
    assert cli_main(["serve", "--port", "0", "--estop-port", "0"]) == 0
    (config,) = configs
    assert config.ws_max_size == MAX_WS_MESSAGE_BYTES
    assert isinstance(config.http, type) and "Guarded" in config.http.__name__
