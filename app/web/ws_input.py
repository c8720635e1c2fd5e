"""What the telemetry stream does with messages a client sends it: a clear error, nothing else.

The stream of the peek-and-pass dashboard (Sharma & How, "Look Before You
Leap", MIT) is one-way: commands go over the REST API, where each one is
validated and answered. A client that writes to ``/ws/stream`` anyway (a
confused script, a fuzzer, an attacker with the token) gets a JSON ``error``
message naming ``message`` and pointing at the REST API; the robot, its
missions and its parameters never change. Messages larger than
``MAX_MESSAGE_BYTES`` close the connection with code 1009 ("message too big").
Error answers are rate-limited so a flood of junk cannot turn the stream into
an amplifier, and reading stops at the first disconnect, which also lets the
frame pump let go of a vanished client at once.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Awaitable, Callable

from starlette.websockets import WebSocket, WebSocketDisconnect

#: largest client message answered with an error; larger ones close the socket [bytes]
MAX_MESSAGE_BYTES = 64 * 1024
#: close code for a message that is too big (RFC 6455)
WS_MESSAGE_TOO_BIG = 1009
#: at most one error answer per this many seconds [s]
ERROR_PERIOD_S = 0.5

SendText = Callable[[str], Awaitable[None]]


def error_message(size: int, kind: str) -> str:
    """The JSON error a client gets for a message of ``size`` bytes (``text`` or ``bytes``)."""
    return json.dumps({
        "type": "error",
        "loc": ["message"],
        "msg": "this stream only sends; it takes no messages. Send commands to the REST API "
               "(POST /api/missions, PATCH /api/params, POST /api/sim/reset, ...; see /docs)",
        "received": {"kind": kind, "bytes": size},
    })


async def answer_client_messages(websocket: WebSocket, send_text: SendText) -> None:
    """Read whatever the client sends and answer with an error until it disconnects.

    Args:
        websocket: an accepted WebSocket.
        send_text: how to send text on it (shared with the frame pump, serialised by the caller).
    """
    last_error_s = -float("inf")
    while True:
        try:
            message = await websocket.receive()
        except (WebSocketDisconnect, RuntimeError):
            return
        if message.get("type") == "websocket.disconnect":
            return
        text, data = message.get("text"), message.get("bytes")
        kind = "text" if text is not None else "bytes"
        size = len(text.encode("utf-8", "replace")) if text is not None else len(data or b"")
        if size > MAX_MESSAGE_BYTES:
            await websocket.close(code=WS_MESSAGE_TOO_BIG, reason="message too big")
            return
        now = time.monotonic()
        if now - last_error_s >= ERROR_PERIOD_S:
            last_error_s = now
            try:
                await send_text(error_message(size, kind))
            except (WebSocketDisconnect, RuntimeError):
                return


def serialised(send_text: SendText) -> SendText:
    """``send_text`` behind a lock, so the frame pump and the error answers never interleave."""
    lock = asyncio.Lock()

    async def send(text: str) -> None:
        async with lock:
            await send_text(text)

    return send
