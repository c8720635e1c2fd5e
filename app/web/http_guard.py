"""The HTTP server's own limits: header deadline, connection cap, request and WebSocket sizes.

The dashboard of the peek-and-pass planner (Sharma & How, "Look Before You
Leap") is served by uvicorn, which on its own gives a client that sends part of
a request and then waits all the time it likes: its keep-alive timer only runs
between requests, and ``limit_concurrency`` answers 503 to *complete* requests
while every half-open connection still holds a file descriptor. A thousand such
connections exhaust the process's descriptors and starve every route, e-stop
included. This module closes that hole at the layer where it lives, the
connection protocol:

- ``guarded_protocol`` wraps uvicorn's HTTP protocol class. A connection that
  has not delivered a whole request (head and body) ``header_timeout_s`` after
  it opened, or after its previous answer, is closed. A connection that would
  go past ``max_connections`` evicts the open one that has waited longest for
  its client to deliver a request (so half-open connections cannot hold every
  slot); when every one has a request in progress it is answered 503 and closed
  at once. Either way the descriptors in use stay below the process limit
  (``connection_cap``). A
  request larger than ``MAX_HEAD_BYTES + MAX_BODY_BYTES`` is cut off.
- ``uvicorn_config`` builds the one server configuration ``peekpass serve``,
  the tests and the load bench use: that protocol, WebSocket messages capped
  at ``MAX_WS_MESSAGE_BYTES`` (fragments counted as they arrive) and a small
  WebSocket queue.

Request bodies are capped once more in the app itself (FastAPI's
``max_body_size``, a 413 before the body is read); the e-stop that no HTTP
load can starve is ``app.web.estop_listener``.
"""

from __future__ import annotations

import asyncio
import logging
import resource
import time
from typing import Any

import uvicorn

from app.settings import Settings
from app.web.ws_input import MAX_MESSAGE_BYTES

log = logging.getLogger(__name__)

#: largest request body the API reads [bytes]
MAX_BODY_BYTES = 64 * 1024
#: largest request line plus headers [bytes]
MAX_HEAD_BYTES = 16 * 1024
#: largest WebSocket message, fragments included [bytes]
MAX_WS_MESSAGE_BYTES = MAX_MESSAGE_BYTES
#: WebSocket messages buffered per connection before reading pauses
WS_MAX_QUEUE = 8
#: file descriptors kept free below the process limit for everything else
#: (CAN bus, run database, viser, e-stop listener, planner process pipes)
FD_RESERVE = 128
#: at most one "connection refused" warning per this many seconds [s]
WARN_PERIOD_S = 10.0

_OVER_CAP = (b"HTTP/1.1 503 Service Unavailable\r\nConnection: close\r\nContent-Length: 0\r\n\r\n")
_TOO_LARGE = (b"HTTP/1.1 413 Content Too Large\r\nConnection: close\r\nContent-Length: 0\r\n\r\n")


def connection_cap(requested: int) -> int:
    """``requested`` connections, lowered to stay ``FD_RESERVE`` below the soft descriptor limit."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY:
        return requested
    return max(1, min(requested, int(soft) - FD_RESERVE))


class _Warner:
    """Rate-limited warnings, so an attack does not also flood the log."""

    last_s = -float("inf")
    suppressed = 0

    @classmethod
    def warn(cls, message: str) -> None:
        now = time.monotonic()
        if now - cls.last_s < WARN_PERIOD_S:
            cls.suppressed += 1
            return
        log.warning("%s (%d similar suppressed)", message, cls.suppressed)
        cls.last_s, cls.suppressed = now, 0


class _RequestDeadline:
    """Mixin over a uvicorn HTTP protocol (httptools or h11): the limits of this module.

    Relies on the members both uvicorn protocols share: ``connections``,
    ``transport``, ``loop``, ``cycle`` (with ``more_body`` and
    ``response_complete``), ``connection_made``, ``data_received``,
    ``on_response_complete``, ``handle_websocket_upgrade`` and ``connection_lost``.
    """

    header_timeout_s: float = 5.0
    max_connections: int = 256
    max_request_bytes: int = MAX_HEAD_BYTES + MAX_BODY_BYTES

    #: connections of this server being closed by this module (evicted or refused), not yet gone;
    #: each ``guarded_protocol`` class has its own
    closing: set[Any] = set()
    #: connections whose request clock runs, longest waiting first (a dict as an ordered set)
    waiting: dict[Any, None] = {}

    connections: set[Any]
    transport: asyncio.Transport
    loop: asyncio.AbstractEventLoop
    cycle: Any
    _deadline: asyncio.TimerHandle | None = None
    _request_bytes: int = 0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)  # type: ignore[misc]
        self._arm()
        if len(self.connections) - len(self.closing) > self.max_connections and not self._evict():
            _Warner.warn(f"HTTP connection refused: {self.max_connections} connections open, "
                         "each with a request in progress")
            self._disarm()
            self.waiting.pop(self, None)
            self.closing.add(self)
            transport.write(_OVER_CAP)
            transport.close()

    def _evict(self) -> bool:
        """Close the connection that has waited longest for its client to deliver a request.

        Past the cap a newcomer takes the slot of the oldest connection with no
        request in progress (its head or body still arriving, or idle between
        requests), so half-open connections cannot hold every slot; only when
        each one has a request in progress is the newcomer refused.
        """
        victim = next((conn for conn in self.waiting
                       if conn is not self and conn not in self.closing and conn._waiting_on_client()),
                      None)
        if victim is None:
            return False
        _Warner.warn(f"HTTP connection evicted: {self.max_connections} connections open, the one "
                     "waiting longest for a request made way for a new one")
        victim._disarm()
        self.waiting.pop(victim, None)
        self.closing.add(victim)
        victim.transport.close()
        return True

    def data_received(self, data: bytes) -> None:
        self._request_bytes += len(data)
        if self._request_bytes > self.max_request_bytes and self._waiting_on_client():
            _Warner.warn("HTTP request over the size limit: connection closed")
            self.transport.write(_TOO_LARGE)
            self.transport.close()
            return
        super().data_received(data)  # type: ignore[misc]

    def on_response_complete(self) -> None:
        super().on_response_complete()  # type: ignore[misc]
        if not self.transport.is_closing():
            self._arm()

    def handle_websocket_upgrade(self, *args: Any) -> None:
        self._disarm()  # the WebSocket protocol takes over, with its own limits
        self.waiting.pop(self, None)
        super().handle_websocket_upgrade(*args)  # type: ignore[misc]

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        self.closing.discard(self)
        self.waiting.pop(self, None)
        super().connection_lost(exc)  # type: ignore[misc]

    def _arm(self) -> None:
        """Start the clock for the next request: it must arrive whole within the deadline."""
        self._disarm()
        self._request_bytes = 0
        self.waiting.pop(self, None)
        self.waiting[self] = None  # now the one waiting least
        self._deadline = self.loop.call_later(self.header_timeout_s, self._deadline_passed)

    def _disarm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def _waiting_on_client(self) -> bool:
        """No request yet, a finished one, or one whose body is still arriving."""
        cycle = self.cycle
        return cycle is None or bool(cycle.response_complete) or bool(cycle.more_body)

    def _deadline_passed(self) -> None:
        self._deadline = None
        if self._waiting_on_client() and not self.transport.is_closing():
            _Warner.warn(f"HTTP request not complete within {self.header_timeout_s:g} s: "
                         "connection closed")
            self.transport.close()


def guarded_protocol(header_timeout_s: float, max_connections: int) -> type[asyncio.Protocol]:
    """uvicorn's HTTP protocol class with this module's limits (see ``_RequestDeadline``).

    Args:
        header_timeout_s: a whole request must arrive within this after the
            connection opens or the previous answer ends [s].
        max_connections: open HTTP and WebSocket connections allowed at once.
    """
    from uvicorn.protocols.http.auto import AutoHTTPProtocol

    attrs = {"header_timeout_s": float(header_timeout_s), "max_connections": int(max_connections),
             "closing": set(), "waiting": {}}
    guarded: type[asyncio.Protocol] = type(
        f"Guarded{AutoHTTPProtocol.__name__}", (_RequestDeadline, AutoHTTPProtocol), attrs)
    return guarded


def uvicorn_config(app: Any, settings: Settings, *, host: str | None = None,
                   port: int | None = None, **extra: Any) -> uvicorn.Config:
    """The uvicorn configuration every peekpass server uses.

    Args:
        app: the ASGI app.
        settings: connection cap and header deadline (``http_max_connections``,
            ``http_header_timeout_s``), bind address and port.
        host: bind address (default ``settings.host``).
        port: port (default ``settings.port``).
        extra: further ``uvicorn.Config`` arguments (e.g. ``log_level``).
    """
    cap = connection_cap(settings.http_max_connections)
    if cap < settings.http_max_connections:
        log.warning("HTTP connection cap lowered from %d to %d: the process may open only %d files",
                    settings.http_max_connections, cap, cap + FD_RESERVE)
    options: dict[str, Any] = {"log_level": "warning", **extra}
    return uvicorn.Config(
        app,
        host=settings.host if host is None else host,
        port=settings.port if port is None else port,
        http=guarded_protocol(settings.http_header_timeout_s, cap),
        ws_max_size=MAX_WS_MESSAGE_BYTES,
        ws_max_queue=WS_MAX_QUEUE,
        timeout_keep_alive=max(1, round(settings.http_header_timeout_s)),
        backlog=min(2048, 4 * cap),
        **options,
    )
