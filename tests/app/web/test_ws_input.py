"""Bad WebSocket input: junk, NaN/inf, commands that do not belong, huge and broken frames.

Both WebSockets are covered: the telemetry stream (which takes no messages and
says so) and the viser 3D view (whose GUI sliders reach the planner). In every
case the answer is a clear error or a closed connection, the server keeps
running, and the robot's state, missions, parameters and scenario are
unchanged.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketTestSession
from starlette.websockets import WebSocketDisconnect
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as ws_connect

from app.runtime.loop import Runtime
from app.web import ws_input
from app.web.main import create_app
from app.web.ws_input import MAX_MESSAGE_BYTES
from bench.child import ThreadedServer
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend


@pytest.fixture
def app_client(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime]]:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(),
                      planner=GoalPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime


def robot_facts(client: TestClient, runtime: Runtime) -> dict[str, Any]:
    """Everything a stray message must not change."""
    state = client.get("/api/state").json()
    return {
        "params": client.get("/api/params").json(),
        "missions": client.get("/api/missions").json(),
        "scenario": state["scenario"], "mode": state["mode"], "estop": state["estop"],
        "planner": state["planner"], "goal": runtime.backend.goal,  # type: ignore[attr-defined]
        "robot_y": round(state["robot"]["y"], 9), "robot_theta": round(state["robot"]["theta"], 9),
    }


def next_error(ws: WebSocketTestSession, limit: int = 200) -> dict[str, Any]:
    for _ in range(limit):
        message = json.loads(ws.receive_text())
        if message["type"] == "error":
            return dict(message)
    raise AssertionError("no error answer")


JUNK: list[str | bytes] = [
    "hello",
    "{not json",
    '{"alpha_peek": NaN}',
    '{"goal": {"x": Infinity, "y": -Infinity}}',
    json.dumps({"goal": {"x": 1e9, "y": 0.0}}),
    json.dumps({"type": "mission", "goal": {"x": -50.0, "y": 7.0}}),
    json.dumps({"scenario": "no-such-hallway"}),
    json.dumps({"type": "estop/reset"}),
    "\u0000\udcff" * 10,
    b"\x00\xff\xfe" * 100,
    os.urandom(4096),
    "[" * 10_000,
]


def test_stream_answers_junk_with_an_error_and_changes_nothing(
    app_client: tuple[TestClient, Runtime], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ws_input, "ERROR_PERIOD_S", 0.05)
    client, runtime = app_client
    before = robot_facts(client, runtime)
    with client.websocket_connect("/ws/stream") as ws:
        for junk in JUNK:
            if isinstance(junk, bytes):
                ws.send_bytes(junk)
            else:
                ws.send_text(junk)
            error = next_error(ws)
            assert error["loc"] == ["message"] and "REST" in error["msg"]
            time.sleep(0.06)  # error answers are rate-limited
        seq = runtime.snapshot.seq
        for _ in range(500):  # frames queued meanwhile, then the live ones
            frame = json.loads(ws.receive_text())
            if frame["type"] == "frame" and frame["seq"] >= seq:
                break
        else:
            raise AssertionError("the stream stopped")
    assert robot_facts(client, runtime) == before
    assert runtime.running and not runtime.snapshot.faults


def test_a_flood_gets_few_answers_and_the_stream_goes_on(
    app_client: tuple[TestClient, Runtime],
) -> None:
    client, runtime = app_client
    before = robot_facts(client, runtime)
    with client.websocket_connect("/ws/stream") as ws:
        for i in range(300):
            ws.send_text(f'{{"v": {i}, "omega": NaN}}')
        messages = [json.loads(ws.receive_text()) for _ in range(20)]
    errors = [m for m in messages if m["type"] == "error"]
    assert 1 <= len(errors) <= 3
    assert sum(m["type"] == "frame" for m in messages) >= 15
    assert robot_facts(client, runtime) == before


def test_an_oversized_message_closes_the_connection_with_1009(
    app_client: tuple[TestClient, Runtime],
) -> None:
    client, runtime = app_client
    before = robot_facts(client, runtime)
    with client.websocket_connect("/ws/stream") as ws:
        ws.send_text("x" * (MAX_MESSAGE_BYTES + 1))
        with pytest.raises(WebSocketDisconnect) as info:
            for _ in range(200):
                ws.receive_text()
    assert info.value.code == 1009
    with client.websocket_connect("/ws/stream") as ws:  # the next client is served as usual
        assert json.loads(ws.receive_text())["type"] in ("grid", "frame")
    assert robot_facts(client, runtime) == before


@pytest.fixture
def live(tmp_path: Path) -> Iterator[tuple[ThreadedServer, Runtime]]:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(),
                      planner=GoalPlanner())
    with ThreadedServer(create_app(runtime.settings, runtime=runtime)) as server:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        yield server, runtime


def test_messages_beyond_the_server_limit_and_broken_frames_are_refused(
    live: tuple[ThreadedServer, Runtime],
) -> None:
    server, runtime = live
    params = runtime.params()
    with ws_connect(server.ws_url, max_size=None) as ws:
        ws.send("y" * (2 << 20))  # over the server's own frame limit: refused while reading
        with pytest.raises(ConnectionClosed) as info:
            for _ in range(200):
                ws.recv(timeout=5.0)
    assert info.value.rcvd is not None and info.value.rcvd.code == 1009
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
    key = "dGhlIHNhbXBsZSBub25jZQ=="
    sock.sendall(f"GET /ws/stream HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                 f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                 "Sec-WebSocket-Version: 13\r\n\r\n".encode())
    sock.recv(4096)
    sock.sendall(b"\x8f\x05hello")  # reserved opcode, unmasked: a protocol error
    sock.settimeout(5.0)
    data = b""
    with pytest.raises((ConnectionError, TimeoutError)):
        while chunk := sock.recv(65536):
            data += chunk
        raise ConnectionError("closed")
    sock.close()
    assert b"\x88" in data, "the server closes with a close frame"
    with ws_connect(server.ws_url) as ws:
        assert json.loads(ws.recv(timeout=5.0))["type"] in ("grid", "frame")
    assert runtime.params() == params and runtime.running and not runtime.snapshot.faults


# -- the viser view's WebSocket and GUI --------------------------------------------------


@pytest.fixture
def viz(app_client: tuple[TestClient, Runtime]) -> Iterator[Any]:
    from app.web.viz.scene import VizScene

    _, runtime = app_client
    scene = VizScene(runtime, host="127.0.0.1", port=0)
    scene.start()
    try:
        yield scene
    finally:
        scene.stop()


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e300, -5.0])
def test_viser_slider_refuses_non_finite_and_out_of_range(
    viz: Any, app_client: tuple[TestClient, Runtime], value: float
) -> None:
    client, runtime = app_client
    before = robot_facts(client, runtime)
    slider = viz._sliders["alpha_peek"]
    slider.value = value
    viz._on_slider("alpha_peek")  # what viser's thread pool runs when a client moves it
    assert robot_facts(client, runtime) == before
    assert slider.value == pytest.approx(before["params"]["params"]["alpha_peek"])


def test_viser_socket_survives_junk(viz: Any, app_client: tuple[TestClient, Runtime]) -> None:
    import viser

    client, runtime = app_client
    before = robot_facts(client, runtime)
    url = f"ws://127.0.0.1:{viz.port}"
    protocol = f"viser-v{viser.__version__}"
    for junk in (b"\x00" * 64, os.urandom(2048), b"\x81\xa4type\xa5Bogus"):
        try:
            with ws_connect(url, subprotocols=[protocol], open_timeout=5.0) as ws:  # type: ignore[list-item]
                ws.send(junk)
                ws.send("plain text where msgpack belongs")
                time.sleep(0.1)
        except ConnectionClosed:
            pass
    with ws_connect(url, subprotocols=[protocol], open_timeout=5.0) as ws:  # type: ignore[list-item]
        assert ws.recv(timeout=5.0)  # a fresh client still gets the scene
    assert robot_facts(client, runtime) == before
    assert runtime.running


# -- the viser port applies the API's access rules (gate in front of viser) ---------------

VISER_TOKEN = "correct-horse-battery-staple-42"


@pytest.fixture
def guarded_viz(tmp_path: Path) -> Iterator[tuple[Any, Runtime]]:
    from app.web.security import AccessPolicy
    from app.web.viz.scene import VizScene

    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False, token=VISER_TOKEN),
                      backend=HallwayBackend(), planner=GoalPlanner())
    runtime.start()
    scene = VizScene(runtime, host="127.0.0.1", port=0, policy=AccessPolicy.build(VISER_TOKEN))
    scene.start()
    try:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield scene, runtime
    finally:
        scene.stop()
        runtime.stop()


def move_slider(viz: Any, value: float, host: str = "127.0.0.1", until: Callable[[], bool] | None = None,
                **connect: Any) -> None:
    """What the issue's attacker did: a viser GUI update for alpha_peek, sent over the viser socket.

    viser counts a client as connected once it reports its camera, so that comes first. With
    ``until``, the socket stays open until it holds (at most 10 s): viser runs the slider's
    callback on its thread pool, and a client that leaves first may take its update with it.
    """
    import msgspec
    import viser

    camera = {"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
              "position": (0.0, 0.0, 5.0), "fov": 1.0, "near": 0.01, "far": 100.0,
              "image_height": 480, "image_width": 640, "look_at": (0.0, 0.0, 0.0),
              "up_direction": (0.0, 0.0, 1.0)}
    update = {"type": "GuiUpdateMessage", "uuid": viz._sliders["alpha_peek"]._impl.uuid,
              "updates": {"value": value}}
    sock = socket.create_connection(("127.0.0.1", viz.port), timeout=5.0)
    with ws_connect(f"ws://{host}:{viz.port}", sock=sock, open_timeout=5.0,
                    subprotocols=[f"viser-v{viser.__version__}"], **connect) as ws:  # type: ignore[list-item]
        ws.recv(timeout=5.0)
        ws.send(msgspec.msgpack.encode(camera))
        ws.send(msgspec.msgpack.encode(update))
        if until is None:
            time.sleep(0.3)  # let viser's thread pool run the callback before closing
        else:
            wait_for(until, timeout_s=10.0)


def test_viser_refuses_other_origins_and_tokenless_sockets(guarded_viz: tuple[Any, Runtime]) -> None:
    from websockets.exceptions import InvalidStatus

    viz, runtime = guarded_viz
    alpha = runtime.params()["alpha_peek"]
    cookie = {"Cookie": f"peekpass_token={VISER_TOKEN}"}
    attempts: list[tuple[dict[str, Any], int]] = [
        ({"origin": "http://evil.com", "additional_headers": cookie}, 403),
        ({"origin": "http://evil.com"}, 403),
        ({}, 401),
        ({"additional_headers": {"Cookie": "peekpass_token=guess"}}, 401),
        ({"host": "evil.com"}, 421),  # DNS rebinding: the page's name, no token
    ]
    for connect, status in attempts:
        with pytest.raises(InvalidStatus) as info:
            move_slider(viz, 1.0, **connect)
        assert info.value.response.status_code == status, connect
    assert runtime.params()["alpha_peek"] == alpha
    assert viz.gate.refused == {403: 2, 401: 2, 421: 1}
    # the same message from the signed-in viewer's own page moves the slider: the attack was real
    move_slider(viz, 0.9, origin=f"http://127.0.0.1:{viz.port}", additional_headers=cookie,
                until=lambda: runtime.params()["alpha_peek"] == pytest.approx(0.9))


def test_viser_page_signs_in_and_serves_without_the_token(guarded_viz: tuple[Any, Runtime]) -> None:
    import httpx

    viz, _ = guarded_viz
    base = f"http://127.0.0.1:{viz.port}"
    assert httpx.get(base + "/", timeout=5.0).status_code == 200  # the page holds nothing secret
    signed = httpx.get(f"{base}/?token={VISER_TOKEN}", timeout=5.0, follow_redirects=False)
    assert signed.status_code == 303 and "HttpOnly" in signed.headers["set-cookie"]
    assert httpx.get(base + "/", headers={"Host": "evil.com"}, timeout=5.0).status_code == 421


def test_viser_refuses_other_origins_without_a_token_too(viz: Any) -> None:
    from websockets.exceptions import InvalidStatus

    alpha = viz.runtime.params()["alpha_peek"]
    with pytest.raises(InvalidStatus) as info:
        move_slider(viz, 1.0, origin="http://evil.com")
    assert info.value.response.status_code == 403
    assert viz.runtime.params()["alpha_peek"] == alpha
    # a local script without a browser Origin is a loopback client
    move_slider(viz, 0.8, until=lambda: viz.runtime.params()["alpha_peek"] == pytest.approx(0.8))


def test_the_app_starts_the_gated_viser_view_in_its_lifespan(tmp_path: Path) -> None:
    from websockets.exceptions import InvalidStatus

    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False, viser=True, viser_port=0),
                      backend=HallwayBackend(), planner=GoalPlanner())
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app):  # the lifespan runs inside a running event loop, as under uvicorn
        viz = app.state.viz
        assert viz is not None and viz.gate is not None and viz.port == viz.gate.port
        with pytest.raises(InvalidStatus) as info:
            move_slider(viz, 1.0, origin="http://evil.com")
        assert info.value.response.status_code == 403
    assert app.state.viz.gate._server is None  # stopped with the app
