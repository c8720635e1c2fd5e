"""``WS /ws/stream``: frames per tick, the grid image, and latest-only delivery."""

from __future__ import annotations

import asyncio
import base64
import json
import zlib
from collections.abc import Awaitable, Callable
from typing import Any

import jsonschema_rs
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.routes.stream import pump_frames
from planner.config import PlannerParams
from planner.mapping import build_local_map, map_bounds
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation
from recording.frames import encode_png_rgb, planner_costmap
from recording.stream_schema import GridMessage, StreamFrame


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
    GridMessage.model_validate(grid_msg)
    rgb = decode_png_rgb(base64.b64decode(grid_msg["png"]))
    assert rgb.shape == (grid_msg["rows"], grid_msg["cols"], 3)
    # the planner's cell size (0.05 m) over the fake's 0.1 m map: the same area
    assert grid_msg["resolution"] == PlannerParams().costmap_resolution_m
    assert grid_msg["rows"] * grid_msg["resolution"] == pytest.approx(obs.grid.rows * obs.grid.resolution_m)
    assert grid_msg["origin"] == [obs.grid.origin_x_m, obs.grid.origin_y_m]
    assert (rgb[rgb[..., 2] == 255, 0] == 255).all()  # occupied cells are lethal
    assert (rgb[..., 1] > 0).any() and (rgb[..., 1] == 0).any()


def test_streamed_cost_grid_is_the_planners_costmap() -> None:
    """The grid's R channel is p_coll^0 as the planner scores it (lethal zone plus the
    quadratic inflation band), not a display-only cost."""
    from recording.frames import FrameEncoder, grid_rgb
    from tests.app.conftest import fast_settings

    obs = hallway_observation(RobotState(3.0, 0.0, 0.0, 1.0, 0.0), (Walker(6.0, 0.3, 0.8),), goal_x_m=40.0,
                              length_m=20.0)
    params = PlannerParams(inflation_m=0.6, inflation_peak=0.7)
    planner_map = build_local_map(obs, map_bounds(obs.grid), params.costmap_resolution_m,
                                  params.inflation_m, params.inflation_peak)
    encoder = FrameEncoder(fast_settings())
    encoder._update_grid(obs, params.model_dump())
    msg = json.loads(encoder._grid_bytes)
    rgb = decode_png_rgb(base64.b64decode(msg["png"]))
    assert (msg["rows"], msg["cols"]) == planner_map.cost.shape
    np.testing.assert_array_equal(rgb[..., 0], np.rint(planner_map.cost * 255).astype(np.uint8))
    np.testing.assert_array_equal(rgb[..., 1] == 255, planner_map.visible)
    np.testing.assert_array_equal(rgb[..., 2] == 255, planner_map.occupied)
    # the band is the planner's: 0.7 * 255 next to the lethal zone, nothing 0.6 m beyond it
    band = planner_map.cost[(planner_map.cost > 0) & (planner_map.cost < 1)]
    assert band.max() <= 0.7 and band.max() > 0.6
    assert planner_map.clearance_m[planner_map.cost > 0].max() <= obs.robot_radius_m + 0.025 + 0.6
    np.testing.assert_array_equal(grid_rgb(planner_costmap(obs, params.model_dump()), planner_map.visible),
                                  rgb)


def test_a_real_frame_validates_against_the_published_schema(client: TestClient) -> None:
    schema = client.get("/api/stream/schema").json()
    assert {"StreamFrame", "GridMessage"} <= set(schema["$defs"])
    frame_schema = schema["$defs"]["StreamFrame"]
    messages = read_messages(client, 4)
    frames = [m for m in messages if m["type"] == "frame"]
    assert frames
    for frame in frames:
        StreamFrame.model_validate(frame)
        # every key the server sends is declared in the schema, and every required key is sent
        assert set(frame) <= set(frame_schema["properties"])
        assert set(frame_schema["required"]) <= set(frame)
    validator = jsonschema_rs.validator_for(schema)
    for message in messages:
        validator.validate(message)
    broken = dict(frames[0], seq="seven")
    assert not validator.is_valid(broken)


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


def test_png_encoder_roundtrip() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    assert (decode_png_rgb(encode_png_rgb(rgb)) == rgb).all()


#: WebSocket clients of the encode-once test
CLIENTS = 4
#: ticks it runs by hand
TICKS = 6


def test_each_tick_is_encoded_once_for_all_clients(runtime: Runtime) -> None:
    """With several clients the encoder runs once per tick, and every client gets the same text."""
    encoder = runtime._encoder
    encoded: list[int] = []
    real_encode = encoder.encode

    def counting_encode(*args: Any, **kwargs: Any) -> Any:
        snap = real_encode(*args, **kwargs)
        encoded.append(snap.seq)
        return snap

    encoder.encode = counting_encode  # type: ignore[method-assign]
    sent: dict[int, dict[int, str]] = {i: {} for i in range(CLIENTS)}

    def sender(client_id: int) -> Callable[[str], Awaitable[None]]:
        async def send(text: str) -> None:
            message = json.loads(text)
            if message["type"] == "frame":
                sent[client_id][message["seq"]] = text
        return send

    async def drive() -> None:
        pumps = [asyncio.create_task(pump_frames(runtime, sender(i))) for i in range(CLIENTS)]
        await asyncio.sleep(0)
        for _ in range(TICKS):
            runtime.tick()  # by hand, in the event loop's thread: no loop thread runs
            for _ in range(200):  # every client has sent this tick's frame (bounded wait)
                if all(runtime.snapshot.seq in got for got in sent.values()):
                    break
                await asyncio.sleep(0.001)
        for task in pumps:
            task.cancel()
        await asyncio.gather(*pumps, return_exceptions=True)

    with runtime.lock:
        runtime.backend.start()
    asyncio.run(drive())
    seqs = list(range(1, TICKS + 1))
    assert encoded == seqs  # one encode per tick, none per client
    for got in sent.values():
        assert sorted(got) == seqs  # every client got every tick's frame
        assert all(got[seq] == sent[0][seq] for seq in seqs)  # the same text for all
