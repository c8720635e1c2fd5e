"""``WS /ws/stream``: frames per tick, the grid image, and latest-only delivery."""

from __future__ import annotations

import asyncio
import base64
import json
import zlib

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.frames import encode_png_rgb, static_cost
from app.routes.stream import pump_frames
from app.runtime import Runtime


def read_messages(client: TestClient, count: int) -> list[dict]:  # type: ignore[type-arg]
    with client.websocket_connect("/ws/stream") as ws:
        return [json.loads(ws.receive_text()) for _ in range(count)]


def decode_png_rgb(data: bytes) -> np.ndarray:
    """Minimal decoder for our own filter-0 RGB PNGs."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        length = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height = int.from_bytes(body[:4], "big"), int.from_bytes(body[4:8], "big")
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + width * 3)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(height, width, 3)


def test_stream_sends_grid_then_frames_with_the_plan(client: TestClient, runtime: Runtime) -> None:
    messages = read_messages(client, 6)
    assert messages[0]["type"] == "grid"
    frames = [m for m in messages if m["type"] == "frame"]
    assert len(frames) >= 4
    seqs = [f["seq"] for f in frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    f = frames[-1]
    for key in ("robot", "humans", "candidates", "chosen", "maneuver", "params", "params_version",
                "metrics", "mission", "command", "t", "wall"):
        assert key in f, key
    assert len(f["candidates"]) == 3 and f["chosen"]["terms"]["rho"] == 0.3
    assert len(f["candidates"][0]["xy_cm"]) == 11
    assert np.asarray(f["psi_cm"]).shape[1:] == (6, 2)  # 10 steps at stride 2, last kept
    assert f["psi_cm"][0][0] == [800, 800]  # the fake planner's Psi sits at (8 m, 8 m)
    assert abs(f["candidates"][0]["xy_cm"][0][0] / 100 - f["robot"]["x"]) < 0.5


def test_grid_image_matches_the_map(client: TestClient, runtime: Runtime) -> None:
    grid_msg = read_messages(client, 1)[0]
    obs = runtime.snapshot.obs
    assert obs is not None
    rgb = decode_png_rgb(base64.b64decode(grid_msg["png"]))
    assert rgb.shape == (obs.grid.rows, obs.grid.cols, 3)
    assert grid_msg["origin"] == [obs.grid.origin_x_m, obs.grid.origin_y_m]
    assert ((rgb[..., 2] == 255) == obs.static_occupied).all()
    assert (rgb[obs.static_occupied, 0] == 255).all()
    assert (rgb[..., 1] > 0).any() and (rgb[..., 1] == 0).any()


def test_grid_is_resent_at_least_once_a_second(client: TestClient) -> None:
    with client.websocket_connect("/ws/stream") as ws:
        ws.receive_text()
        walls: list[float] = []
        grids = 0
        while not grids:  # frames carry the loop's wall time: the grid comes within 1 s of it
            message = json.loads(ws.receive_text())
            grids += message["type"] == "grid"
            if message["type"] == "frame":
                walls.append(message["wall"])
    assert walls and walls[-1] - walls[0] <= 1.0 + 0.2, "frames more than a second apart, no grid"


def test_stream_follows_the_loop_frame_by_frame(client: TestClient, runtime: Runtime) -> None:
    with client.websocket_connect("/ws/stream") as ws:
        seqs: list[int] = []
        start_seq = runtime.snapshot.seq
        while not seqs or seqs[-1] < start_seq + 10:
            message = json.loads(ws.receive_text())
            if message["type"] == "frame":
                seqs.append(message["seq"])
    assert seqs == sorted(set(seqs))  # in order, none twice
    assert len(seqs) >= 10 // 2, f"a fast client got only {len(seqs)} of ~10 frames"


#: how many ticks each frame send of the slow client lasts
SLOW_TICKS = 5


def test_slow_client_skips_stale_frames_and_never_slows_the_loop(runtime: Runtime) -> None:
    runtime.start()
    try:
        received: list[int] = []

        async def slow_send(text: str) -> None:
            message = json.loads(text)
            if message["type"] == "frame":
                received.append(message["seq"])
                due = message["seq"] + SLOW_TICKS
                for _ in range(4000):  # a client SLOW_TICKS ticks slow per frame (20 s at most)
                    if runtime.snapshot.seq >= due:
                        break
                    await asyncio.sleep(0.005)
                else:
                    raise AssertionError("the loop stopped ticking while a client was slow")
            if len(received) >= 5:
                raise ConnectionError("done")

        with pytest.raises(ConnectionError):
            asyncio.run(pump_frames(runtime, slow_send))
        last_tick = runtime.snapshot.seq
    finally:
        runtime.stop()
    gaps = np.diff(received)
    # stale frames were skipped, not queued: the loop went on ticking during each slow
    # send, and the next frame sent is the newest one
    assert (gaps >= SLOW_TICKS).all(), received
    assert last_tick >= received[-1]


def test_png_encoder_roundtrip_and_static_cost() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    assert (decode_png_rgb(encode_png_rgb(rgb)) == rgb).all()
    occ = np.zeros((5, 20), dtype=bool)
    occ[:, 0] = True
    cost = static_cost(occ, 0.1)
    assert cost[0, 0] == 255 and cost[0, 1] > cost[0, 5] > cost[0, 15] == 0
