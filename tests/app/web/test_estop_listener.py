"""The reserved e-stop listener: the API's access rules, its own small budget, one job."""

from __future__ import annotations

import contextlib
import json
import socket
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.cli import main as cli_main
from app.runtime.loop import Runtime
from app.web.estop_door import DoorStats, EstopDoor
from app.web.estop_listener import MAX_CLIENTS, MAX_REQUEST_BYTES, EstopListener
from app.web.main import create_app
from app.web.security import AccessPolicy
from planner.state import Command
from tests.app.attacks import KEEP_OPEN, start_connect_flood
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

TOKEN = "correct-horse-battery-staple-42"


def ask(port: int, request: bytes) -> tuple[int, dict[str, object]]:
    """Send one raw request; the status and JSON body of the answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=5.0) as sock:
        sock.sendall(request)
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), json.loads(body)


def post(path: str = "/estop", *headers: str, host: str = "127.0.0.1") -> bytes:
    lines = [f"POST {path} HTTP/1.1", f"Host: {host}", *headers, "", ""]
    return "\r\n".join(lines).encode()


@pytest.fixture
def runtime(tmp_path: Path) -> Iterator[Runtime]:
    rt = Runtime(fast_settings(data_dir=tmp_path, demo=True), backend=HallwayBackend(),
                 planner=GoalPlanner())
    rt.start()
    wait_for(lambda: rt.snapshot.decision is not None and rt.snapshot.decision.command.v_mps > 0)
    try:
        yield rt
    finally:
        rt.stop()


def test_the_token_origin_and_host_rules_of_the_api_apply(runtime: Runtime) -> None:
    with EstopListener(runtime, AccessPolicy.build(TOKEN)) as listener:
        assert ask(listener.port, post())[0] == 401
        assert ask(listener.port, post("/estop", "Authorization: Bearer nope"))[0] == 401
        auth = f"Authorization: Bearer {TOKEN}"
        status, body = ask(listener.port, post("/estop", auth, "Origin: http://evil.com"))
        assert status == 403 and body["detail"][0]["loc"] == ["header", "origin"]  # type: ignore[index]
        assert ask(listener.port, post("/estop", "Cookie: peekpass_token=x", host="evil.com"))[0] == 421
        assert not runtime.governor.estopped
        status, body = ask(listener.port, post("/api/estop", auth))
        assert status == 200 and body["estop"] is True
        assert runtime.governor.estopped
        assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
        assert listener.answered == {401: 2, 403: 1, 421: 1, 200: 1}


def test_it_does_one_thing_and_refuses_the_rest(runtime: Runtime) -> None:
    with EstopListener(runtime, AccessPolicy()) as listener:
        assert ask(listener.port, b"GET /estop HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")[0] == 405
        assert ask(listener.port, post("/api/estop/reset"))[0] == 404
        assert ask(listener.port, b"\x16\x03\x01junk\r\n\r\n")[0] == 400
        big = post("/estop", "X-Pad: " + "p" * MAX_REQUEST_BYTES)
        assert ask(listener.port, big)[0] in (400, 413)
        assert not runtime.governor.estopped
        assert ask(listener.port, post())[0] == 200  # loopback, no token configured
        assert runtime.governor.estopped


def test_idle_connections_cannot_lock_it(runtime: Runtime) -> None:
    with EstopListener(runtime, AccessPolicy.build(TOKEN)) as listener:
        idle = []
        for _ in range(3 * MAX_CLIENTS):
            sock = socket.create_connection(("127.0.0.1", listener.port), timeout=5.0)
            sock.sendall(b"POST /estop HTTP/1.1\r\nHost: 127.0.0.1\r\n")
            idle.append(sock)
        try:
            wait_for(lambda: listener.dropped >= 2 * MAX_CLIENTS)  # the oldest make way
            status, _ = ask(listener.port, post("/estop", f"X-Peekpass-Token: {TOKEN}"))
            assert status == 200 and runtime.governor.estopped
        finally:
            for sock in idle:
                sock.close()


def test_the_app_starts_it_beside_the_http_server(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=True), backend=HallwayBackend(),
                      planner=GoalPlanner())
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app):
        listener = app.state.estop_listener
        assert isinstance(listener, EstopListener) and listener.port > 0
        assert ask(listener.port, post())[0] == 200
        assert runtime.governor.estopped
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", listener.port), timeout=1.0).close()
    off = Runtime(fast_settings(data_dir=tmp_path, estop_listener=False), backend=HallwayBackend(),
                  planner=GoalPlanner())
    app = create_app(off.settings, runtime=off)
    with TestClient(app):
        assert app.state.estop_listener is None


def test_a_network_facing_estop_listener_needs_a_token(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.delenv("PEEKPASS_TOKEN", raising=False)
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("PEEKPASS_ESTOP_HOST", "0.0.0.0")
    assert cli_main(["serve", "--port", "0", "--estop-port", "0"]) == 2
    assert "refusing to listen on 0.0.0.0" in capsys.readouterr().err


def flood_with_junk(port: int, floods: int) -> None:
    """``floods`` one-second connect floods (the newest 50 connections held open), each with
    20 junk connections beside it: garbage, half requests, bad versions, resets."""
    for _ in range(floods):
        flood = start_connect_flood(port, 1.0)
        junk = [socket.create_connection(("127.0.0.1", port), timeout=5.0) for _ in range(20)]
        for i, sock in enumerate(junk):
            with contextlib.suppress(OSError):
                sock.sendall([b"\x00\xff" * 100, b"POST /estop HTTP/1.1\r\n",
                              b"GET / HTTP/9.9\r\n\r\n", b""][i % 4])
            if i % 5 == 0:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            sock.close()
        out, _ = flood.communicate(timeout=30.0)
        assert int(out) > KEEP_OPEN  # the flood did open connections


def test_connect_floods_and_malformed_clients_cannot_end_it(runtime: Runtime) -> None:
    with EstopListener(runtime, AccessPolicy.build(TOKEN)) as listener:
        flood_with_junk(listener.port, 2)
        assert listener.dropped > 0  # the door closed what the floods left
        assert not runtime.governor.estopped
        status, body = ask(listener.port, post("/estop", f"X-Peekpass-Token: {TOKEN}"))
        assert status == 200 and body["estop"] is True
        assert runtime.governor.estopped
        assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
        assert listener.problem() == ""


def test_the_door_survives_floods_even_when_each_round_comes_late(runtime: Runtime) -> None:
    """The loop itself, in a thread here so a test can slow it: evictions happen, nothing ends it."""
    sock = socket.create_server(("127.0.0.1", 0), backlog=1024)
    sock.setblocking(False)
    wake_r, wake_w = socket.socketpair()
    latched: list[str] = []

    def estop(host: str) -> tuple[int, bytes]:
        latched.append(host)
        return 200, b'{"estop": true}'

    door = EstopDoor(sock, AccessPolicy.build(TOKEN), estop, DoorStats(), wake_r)
    accept = door._accept

    def loaded_accept(*args: Any) -> None:  # a busy machine: each round comes late
        time.sleep(0.01)
        accept(*args)

    door._accept = loaded_accept  # type: ignore[method-assign,assignment]
    thread = threading.Thread(target=door.serve, daemon=True)
    thread.start()
    try:
        port = int(sock.getsockname()[1])
        flood_with_junk(port, 2)
        assert door.stats.dropped.value > 0  # evictions happened
        assert latched == []
        assert ask(port, post("/estop", f"X-Peekpass-Token: {TOKEN}"))[0] == 200
        assert latched == ["127.0.0.1"] and thread.is_alive()
    finally:
        wake_w.close()
        thread.join(timeout=5.0)
        sock.close()
        wake_r.close()
    assert not thread.is_alive()  # the wake pipe's end ends it


def test_if_it_ever_stops_health_degrades_and_the_robot_holds(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=True), backend=HallwayBackend(),
                      planner=GoalPlanner())
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app) as client:
        wait_for(lambda: runtime.snapshot.decision is not None
                 and runtime.snapshot.decision.command.v_mps > 0)
        assert client.get("/api/health").json()["status"] == "ok"
        listener = app.state.estop_listener

        listener.process.kill()  # the door's process dies (a crash, the OOM killer)
        wait_for(lambda: listener.problem() != "")
        health = client.get("/api/health").json()
        assert health["status"] == "degraded"
        assert any("reserved e-stop listener" in r and "stopped" in r for r in health["reasons"])
        wait_for(lambda: any("reserved e-stop listener" in f for f in runtime.snapshot.faults))
        # A hold brakes along the stored fail-safe contingency to rest (not a jump to zero).
        wait_for(lambda: runtime.snapshot.decision is not None and runtime.snapshot.decision.command.v_mps == 0.0,
                 timeout_s=10.0)
        seq = runtime.snapshot.seq
        wait_for(lambda: runtime.snapshot.seq >= seq + 3)
        assert runtime.snapshot.decision is not None
        assert runtime.snapshot.decision.command.v_mps == 0.0  # and it stays at rest
        assert runtime.governor.on_hold
        assert any("reserved e-stop listener" in f
                   for f in client.get("/api/state").json()["faults"])
