"""Nothing listens on TCP but the doors the access rules guard (issue 29 item 3).

viser and the Foxglove SDK cannot check a connection's Origin or token; a port
of theirs that a local process or a page in the operator's browser could reach
directly would go around the gate. These tests read ``/proc`` for what the
server process and its children listen on, and try the attack on every port
found.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import pytest
from websockets.exceptions import InvalidStatus

from app.runtime.loop import Runtime
from bench.child import serve_child
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.proc_sockets import descendants, listening_ports
from tests.app.web.test_ws_input import move_slider

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")


def free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [int(s.getsockname()[1]) for s in socks]
    for s in socks:
        s.close()
    return ports


@pytest.fixture
def viz(tmp_path: Path) -> Iterator[Any]:
    from app.web.viz.scene import VizScene

    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(),
                      planner=GoalPlanner())
    runtime.start()
    scene = VizScene(runtime, host="127.0.0.1", port=0)
    scene.start()
    try:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield scene
    finally:
        scene.stop()
        runtime.stop()


def test_viser_listens_on_no_tcp_port_but_its_gate(viz: Any) -> None:
    before_alpha = viz.runtime.params()["alpha_peek"]
    ports = listening_ports(os.getpid())
    answers = {}
    for port in sorted(ports):  # the attack on every door there is
        try:
            move_slider(SimpleNamespace(port=port, _sliders=viz._sliders), 0.9, origin="http://evil.com")
            answers[port] = 101
        except InvalidStatus as exc:
            answers[port] = exc.response.status_code
    assert viz.runtime.params()["alpha_peek"] == before_alpha
    assert answers == {viz.port: 403}  # only the gate; viser itself is on a Unix socket
    assert oct(viz.socket_path.parent.stat().st_mode & 0o777) == "0o700"


def test_serve_listens_only_on_the_api_the_viser_gate_the_estop_and_foxglove(tmp_path: Path) -> None:
    api, viser, estop, foxglove = free_ports(4)
    env = {"PEEKPASS_VISER": "true", "PEEKPASS_VISER_PORT": str(viser),
           "PEEKPASS_ESTOP_PORT": str(estop), "PEEKPASS_FOXGLOVE_PORT": str(foxglove),
           "PEEKPASS_DEMO": "false"}
    with serve_child(api, tmp_path, extra_env=env, start_timeout_s=120.0) as child:
        health = httpx.get(f"http://127.0.0.1:{api}/api/health", timeout=5.0).json()
        assert health["viser_port"] == viser
        wait_for(lambda: foxglove in listening_ports(child.pid), timeout_s=30.0)
        assert listening_ports(child.pid) == {api, viser, foxglove}
        children = {pid: listening_ports(pid) for pid in descendants(child.pid)}
        # the reserved e-stop's door, a process of its own (app.web.estop_door)
        assert [ports for ports in children.values() if estop in ports] == [{estop}]
        # the Foxglove SDK's own server, in the recorder process, behind the gate on `foxglove`
        assert sorted(len(ports) for ports in children.values() if ports and estop not in ports) == [1]
        # a page on evil.com cannot open the Foxglove stream through its port
        refused = httpx.get(f"http://127.0.0.1:{foxglove}/", timeout=5.0,
                            headers={"Origin": "http://evil.com", "Connection": "Upgrade",
                                     "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
                                     "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
        assert refused.status_code == 403
