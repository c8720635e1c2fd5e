"""``peekpass serve --foxglove-port``: the recorded channels live over the SDK's WebSocket server.

Loopback only; refused with a token (the SDK's server cannot check it).
"""

from __future__ import annotations

import asyncio
import base64
import json
import socket
import struct
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.server import check_serve_settings
from experiments.errors import UsageError
from recording import channels as topics
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import free_port


async def first_tf_messages(port: int, count: int) -> tuple[dict[str, dict], list[bytes]]:
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                  open_timeout=10) as ws:
        advertised: dict[str, dict] = {}
        messages: list[bytes] = []
        subscribed = False
        for _ in range(2000):  # bounded: server info, advertisements, then data
            raw = await asyncio.wait_for(ws.recv(), timeout=10)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") == "advertise":
                    advertised.update({c["topic"]: c for c in msg["channels"]})
                if not subscribed and topics.TF.name in advertised:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": 1, "channelId": advertised[topics.TF.name]["id"]}]}))
                    subscribed = True
            elif raw[0] == 1:  # message data: opcode, subscription id, log time, payload
                (sub_id,) = struct.unpack_from("<I", raw, 1)
                assert sub_id == 1
                messages.append(bytes(raw[13:]))
                if len(messages) >= count:
                    break
        return advertised, messages


@pytest.mark.slow
def test_the_live_server_publishes_the_recorded_channels(tmp_path: Path) -> None:
    port = free_port()
    settings = fast_settings(data_dir=tmp_path, demo=True, record=False, foxglove_port=port)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner())
    with TestClient(create_app(settings, runtime=runtime)) as client:
        wait_for(lambda: client.app.state.recordings.recorder.ticks_written >= 2, timeout_s=10.0)
        advertised, messages = asyncio.run(first_tf_messages(port, count=3))
    assert {t.name for t in topics.TOPICS} - {topics.OPERATOR.name} <= set(advertised)
    tf = advertised[topics.TF.name]
    assert (tf["schemaName"], tf["encoding"]) == ("foxglove.FrameTransform", "protobuf")
    schema = Schema(id=1, name=tf["schemaName"], encoding="protobuf", data=base64.b64decode(tf["schema"]))
    decode = DecoderFactory().decoder_for("protobuf", schema)
    assert decode is not None and len(messages) == 3
    for data in messages:
        msg = decode(data)
        assert (msg.parent_frame_id, msg.child_frame_id) == ("world", "base_link")
        assert msg.translation.x >= 1.0  # the fake hallway's robot starts at x = 1 m and drives on
    assert not (tmp_path / "recordings").exists()  # live only: no file with record=False


def test_the_live_server_is_refused_in_token_mode() -> None:
    settings = fast_settings(token="s3cret-token-of-enough-length", foxglove_port=8765)
    with pytest.raises(UsageError, match="foxglove"):
        check_serve_settings(settings)
    check_serve_settings(fast_settings(foxglove_port=8765))  # loopback, no token: allowed


def test_the_live_port_refuses_a_page_from_another_origin(tmp_path: Path) -> None:
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    port = free_port()
    settings = fast_settings(data_dir=tmp_path, demo=True, record=False, foxglove_port=port)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner())
    with TestClient(create_app(settings, runtime=runtime)) as client:
        wait_for(lambda: client.app.state.recordings.recorder.ticks_written >= 2, timeout_s=10.0)
        for origin, host in (("http://evil.com", "127.0.0.1"), (None, "evil.com")):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
            with pytest.raises(InvalidStatus) as info:
                connect(f"ws://{host}:{port}", sock=sock, subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                        origin=origin, open_timeout=10)
            sock.close()
            assert info.value.response.status_code == (403 if origin else 421)
        assert client.app.state.recordings.live_gate.refused == {403: 1, 421: 1}
        # the Foxglove web app and a local client without an Origin are served
        for origin in ("https://app.foxglove.dev", None):
            with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                         origin=origin, open_timeout=10) as ws:
                assert json.loads(ws.recv(timeout=10))["op"] == "serverInfo"
