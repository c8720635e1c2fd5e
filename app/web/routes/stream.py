"""``WS /ws/stream``: one frame per control tick, latest-only for slow clients.

The loop thread encodes each snapshot once (``recording.frames``); this route only
forwards bytes. A client that is slower than the loop skips to the newest
frame instead of queueing old ones, so it never slows the loop or the other
clients. The costmap/visibility grid goes out as its own ``grid`` message when
it changes and at least every ``grid_period_s``. ``GET /api/stream/schema``
publishes the JSON Schema of both messages (``recording.stream_schema``).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.runtime.loop import Runtime
from app.web.routes.deps import RuntimeDep
from app.web.ws_input import answer_client_messages, serialised
from recording.snapshot import Snapshot
from recording.stream_schema import stream_schema

router = APIRouter(tags=["stream"])


SendText = Callable[[str], Awaitable[None]]


async def pump_frames(runtime: Runtime, send_text: SendText) -> None:
    """Send the newest frame after each tick until ``send_text`` raises.

    While a send is in progress, newer ticks only set a flag; the next send
    takes whatever snapshot is newest then, so stale frames are skipped.
    """
    loop = asyncio.get_running_loop()
    fresh = asyncio.Event()

    def notify(_: Snapshot) -> None:
        if not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(fresh.set)

    unsubscribe = runtime.subscribe(notify)
    period = runtime.settings.grid_period_s
    last_seq = -1
    grid_version = -1
    grid_sent_s = 0.0
    try:
        fresh.set()
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(fresh.wait(), timeout=1.0)
            fresh.clear()
            snap = runtime.snapshot
            if snap.seq == last_seq or not snap.frame:
                continue
            last_seq = snap.seq
            now = time.monotonic()
            if snap.grid and (snap.grid_version != grid_version or now - grid_sent_s >= period):
                await send_text(snap.grid.decode())
                grid_version, grid_sent_s = snap.grid_version, now
            await send_text(snap.frame.decode())
    finally:
        unsubscribe()


@router.get("/api/stream/schema")
def get_stream_schema() -> dict[str, Any]:
    """JSON Schema of the ``/ws/stream`` messages: ``StreamFrame`` and ``GridMessage``."""
    return stream_schema()


@router.websocket("/ws/stream")
async def stream(websocket: WebSocket, runtime: RuntimeDep) -> None:
    await websocket.accept()
    send = serialised(websocket.send_text)
    # client messages get an error answer (app.web.ws_input); a disconnect ends the pump at once
    tasks = {asyncio.create_task(pump_frames(runtime, send)),
             asyncio.create_task(answer_client_messages(websocket, send))}
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(WebSocketDisconnect, RuntimeError, asyncio.CancelledError):
                await task
