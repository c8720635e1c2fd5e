"""``peekpass bench stream``'s weighing of the grid encodings, on grid messages built here."""

from __future__ import annotations

import json

import numpy as np

from bench.stream import deflated_bytes, grid_encodings
from planner.state import GridSpec
from recording.frames import FrameEncoder, encode_png_rgb


def grid_message(rgb: np.ndarray, version: int) -> bytes:
    grid = GridSpec(0.0, -1.5, 0.05, rgb.shape[0], rgb.shape[1])
    return FrameEncoder.grid_message(grid, encode_png_rgb(rgb), version).model_dump_json().encode()


def test_grid_encodings_weigh_each_grid_three_ways() -> None:
    rng = np.random.default_rng(3)
    first = np.zeros((60, 400, 3), dtype=np.uint8)
    first[:5, :, 2] = first[-5:, :, 2] = 255  # walls
    second = first.copy()
    second[20:40, 100:140, 1] = 255  # a visible patch appears
    noisy = rng.integers(0, 256, first.shape, dtype=np.uint8)
    messages = [grid_message(first, 1), grid_message(second, 2), grid_message(noisy, 3)]
    out = grid_encodings(messages)
    assert out["grids"] == 3
    assert out["png_base64_json"] == round(np.mean([len(m) for m in messages]))
    # base64 carries 4 characters per 3 bytes: the binary PNG is smaller, and deflate wins most of it back
    assert out["png_binary"] < out["png_base64_json"]
    assert out["png_base64_json_deflated"] < out["png_base64_json"]
    header = len(json.dumps({**json.loads(messages[0]), "png": ""}, separators=(",", ":")))
    deltas = [encode_png_rgb(first), encode_png_rgb(second ^ first), encode_png_rgb(noisy ^ second)]
    assert out["xor_delta_png"] == round(np.mean([header + len(d) for d in deltas]))
    assert grid_encodings([]) == {"grids": 0}


def test_deflated_bytes_is_the_mean_compressed_size() -> None:
    assert np.isnan(deflated_bytes([]))
    repetitive = b'{"xy_cm":[[100,200],[100,200],[100,200]]}' * 100
    assert deflated_bytes([repetitive]) < len(repetitive) / 10


def test_the_send_timer_times_frames_only_and_passes_everything_through() -> None:
    import asyncio
    import time

    from bench.stream import SendTimer

    wall = time.time()
    texts = [f'{{"type":"frame","seq":7,"wall":{wall},"t":1.0}}', '{"type":"grid","version":1}']

    async def app(scope: dict, receive: object, send: object) -> None:  # type: ignore[type-arg]
        for text in texts:
            await send({"type": "websocket.send", "text": text})  # type: ignore[operator]

    passed: list[dict] = []  # type: ignore[type-arg]

    async def send(message: dict) -> None:  # type: ignore[type-arg]
        passed.append(message)

    timer = SendTimer(app)
    asyncio.run(timer({"type": "websocket"}, None, send))
    asyncio.run(timer({"type": "http"}, None, send))  # not a WebSocket: passed on, not timed
    assert [m["text"] for m in passed] == texts * 2
    assert len(timer.sent_ms) == 1 and timer.sent_ms[0] >= 0.0
