"""Request pacing: the web side may not take the GIL from the control loop, whatever clients do.

The dashboard server and the control loop of the peek-and-pass planner (Sharma
& How, "Look Before You Leap") share one Python process and so one GIL. Every
HTTP request costs the event loop thread about a millisecond of Python
(routing, dependencies, models); clients looping as fast as they can keep that
thread busy all the time, and the control thread, which gives the GIL up at
every pipe read and numpy call, waits for it at each: 40 loopback clients took
the 10 Hz loop to 3.4 ticks/s (issue 29). Rejecting faster does not help: a
client looping on 429s loops faster.

``RequestPacer`` (outermost ASGI middleware) therefore paces HTTP requests per
client address with a token bucket (``rate_per_s``, ``burst``): a request
within the budget goes straight on (a page of run history or a replay counts
``HEAVY_WEIGHT`` requests); one beyond it waits for its turn, asleep
(no CPU, no GIL), so a closed-loop flood slows to the budget; one whose turn
is more than ``MAX_WAIT_S`` away waits ``MAX_WAIT_S`` and gets 429 with
``Retry-After``. ``POST /api/estop`` is never paced, nor are WebSockets (the
stream has its own limits, ``app.web.http_guard``).
"""

from __future__ import annotations

import asyncio
import json
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from starlette.types import ASGIApp, Receive, Scope, Send

#: a request whose turn is further away than this is refused (after waiting this long) [s]
MAX_WAIT_S = 2.0
#: client addresses whose buckets are kept (least recently seen dropped first)
CLIENTS_KEPT = 1024
#: requests never paced: (method, path)
EXEMPT = frozenset({("POST", "/api/estop")})
#: reads that answer with whole pages of history (a 500-run page is ~1 MB) count this many
#: requests each, so a flood of them moves a tenth of the bytes
HEAVY_PREFIXES = ("/api/runs", "/api/replay")
HEAVY_WEIGHT = 10


class _Bucket:
    """One client's bucket: ``next_s`` is when its next request is due at the sustained rate."""

    __slots__ = ("next_s",)

    def __init__(self, now: float) -> None:
        self.next_s = now


class RequestPacer:
    """ASGI middleware pacing HTTP requests per client address (see the module docstring).

    Args:
        app: the app to pace.
        rate_per_s: requests per second each client address is served at, sustained.
        burst: requests a client may send at once before pacing starts.
        clock: monotonic seconds (tests inject one).
    """

    def __init__(self, app: ASGIApp, rate_per_s: float, burst: int,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.app = app
        self._clock = clock
        self.interval_s = 1.0 / rate_per_s
        self.burst_s = burst * self.interval_s
        self._buckets: OrderedDict[str, _Bucket] = OrderedDict()
        #: requests that waited for their turn, and those refused with 429 (for tests and logs)
        self.delayed = 0
        self.refused = 0

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or (scope["method"], scope["path"]) in EXEMPT:
            await self.app(scope, receive, send)
            return
        wait_s = self._turn(scope)
        if wait_s > MAX_WAIT_S:
            self.refused += 1
            await asyncio.sleep(MAX_WAIT_S)
            await _too_many(send)
            return
        if wait_s > 0.0:
            self.delayed += 1
            await asyncio.sleep(wait_s)
        await self.app(scope, receive, send)

    def _turn(self, scope: Scope) -> float:
        """Seconds until this request's turn; books the turn unless it is past ``MAX_WAIT_S``.

        The generic cell rate algorithm: each client's bucket keeps the time its
        next request is due at the sustained rate; a request may run ahead of it
        by up to ``burst`` intervals.
        """
        client = scope.get("client")
        key = str(client[0]) if client else ""
        now = self._clock()
        bucket = self._buckets.get(key)
        if bucket is None:
            bucket = self._buckets[key] = _Bucket(now)
            while len(self._buckets) > CLIENTS_KEPT:
                self._buckets.popitem(last=False)
        self._buckets.move_to_end(key)
        due = max(bucket.next_s, now)
        wait_s = max(0.0, due - self.burst_s - now)
        if wait_s <= MAX_WAIT_S:
            heavy = scope["method"] == "GET" and str(scope["path"]).startswith(HEAVY_PREFIXES)
            bucket.next_s = due + self.interval_s * (HEAVY_WEIGHT if heavy else 1)
        return wait_s


async def _too_many(send: Send) -> None:
    body = json.dumps({"detail": [{"loc": ["request"], "msg": "too many requests from this address; "
                                   "try again later", "type": "rate_limited"}]}).encode()
    headers: list[tuple[bytes, bytes]] = [
        (b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
        (b"retry-after", str(int(MAX_WAIT_S)).encode())]
    message: dict[str, Any] = {"type": "http.response.start", "status": 429, "headers": headers}
    await send(message)
    await send({"type": "http.response.body", "body": body})
