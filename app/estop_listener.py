"""The reserved e-stop: a minimal listener of its own that no load on the HTTP server can starve.

The peek-and-pass planner (Sharma & How, "Look Before You Leap") drives a fast
robot near people, so stopping it must work even while the dashboard server
is busy or under attack (slowloris connections, a request flood). This
listener runs in its own thread on its own socket (``PEEKPASS_ESTOP_HOST``,
``PEEKPASS_ESTOP_PORT``, loopback by default) and knows one request::

    POST /estop HTTP/1.1            (``/api/estop`` is accepted as well)
    Host: 127.0.0.1:8001
    Authorization: Bearer <token>   (when PEEKPASS_TOKEN is set)

It calls ``Runtime.estop``, the method behind ``POST /api/estop``, and answers
``{"estop": true, ...}``. Access follows ``AccessPolicy.refusal``, the API's own
rules (token, Origin, Host). Its budget is small and fixed: at most
``MAX_CLIENTS`` connections at once (a newcomer evicts the oldest unfinished
one, so idle connections cannot lock it), ``REQUEST_DEADLINE_S`` to deliver the
request, ``MAX_REQUEST_BYTES`` per request, one request per connection.

Nothing a client does ends the loop: each round reads the clients with data
before it accepts (and reads each newcomer at once), so a request that came
with its connection is answered before a flood can evict it; an error on one
connection closes that connection only. Should the thread still end or stall,
``problem()`` says so: the app turns it into a runtime fault (the robot stops
and holds) and a ``degraded`` reason in ``/api/health``.

This is a software e-stop: it stops the commands the robot is sent, it does not
cut motor power (see docs/HARDWARE.md for the hardware e-stop).
"""

from __future__ import annotations

import json
import logging
import selectors
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import h11

from app.runtime import Runtime
from app.security import AccessPolicy, error_body

log = logging.getLogger(__name__)

#: request paths that e-stop the robot
ESTOP_PATHS = frozenset({"/estop", "/api/estop"})
#: connections handled at once; a newcomer beyond this evicts the oldest
MAX_CLIENTS = 64
#: a connection must deliver its whole request within this [s]
REQUEST_DEADLINE_S = 2.0
#: largest request head accepted [bytes]
MAX_REQUEST_BYTES = 4096
#: connections the kernel queues for accept (a flood must not make it drop a real e-stop's SYN)
BACKLOG = 1024
#: the loop has not come round for this long: reported as a fault [s]
STALL_S = 5.0
#: pause after an unexpected error in a round, so a repeating one cannot spin [s]
ERROR_PAUSE_S = 0.01
#: at most one warning per this many seconds [s]
WARN_PERIOD_S = 10.0
#: reason latched in the governor
ESTOP_REASON = "operator e-stop (reserved listener)"


@dataclass
class _Pending:
    """A connection still delivering its request."""

    sock: socket.socket
    peer: tuple[Any, ...]
    deadline_s: float
    parser: h11.Connection = field(
        default_factory=lambda: h11.Connection(h11.SERVER, max_incomplete_event_size=MAX_REQUEST_BYTES))
    received: int = 0


def _response(status: int, body: bytes) -> bytes:
    reason = {200: "OK", 400: "Bad Request", 401: "Unauthorized", 403: "Forbidden",
              404: "Not Found", 405: "Method Not Allowed", 413: "Content Too Large",
              421: "Misdirected Request"}.get(status, "Error")
    extra = 'WWW-Authenticate: Bearer realm="peekpass"\r\n' if status == 401 else ""
    head = (f"HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n{extra}\r\n")
    return head.encode("latin-1") + body


class EstopListener:
    """The reserved e-stop listener (a context manager; ``start``/``stop``).

    Args:
        runtime: whose ``estop`` to call.
        policy: the API's access policy.
        host: bind address.
        port: port (0: a free one, see ``port`` after ``start``).
        max_clients: connections handled at once.
        deadline_s: time a connection has to deliver its request [s].
    """

    def __init__(self, runtime: Runtime, policy: AccessPolicy, host: str = "127.0.0.1",
                 port: int = 0, *, max_clients: int = MAX_CLIENTS,
                 deadline_s: float = REQUEST_DEADLINE_S) -> None:
        self.runtime = runtime
        self.policy = policy
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self.deadline_s = deadline_s
        #: requests answered, by status code (for tests and logs)
        self.answered: dict[int, int] = {}
        #: connections closed unanswered (deadline passed, evicted, or gone)
        self.dropped = 0
        self._sock: socket.socket | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        #: per-connection or per-round errors survived (each logged, rate-limited)
        self.errors = 0
        #: why the thread ended, when it did without ``stop``
        self.failure = ""
        self._beat_s = time.monotonic()
        self._warned_s = -float("inf")
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> EstopListener:
        """Bind and start serving.

        Raises:
            OSError: the address cannot be bound (e.g. the port is in use).
        """
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host.strip("[]"), self.port))
            sock.listen(BACKLOG)
        except OSError:
            sock.close()
            raise
        sock.setblocking(False)
        self._sock = sock
        self.port = int(sock.getsockname()[1])
        self._thread = threading.Thread(target=self._serve, name="peekpass-estop", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for s in (self._sock, self._wake_r, self._wake_w):
            if s is not None:
                s.close()

    def __enter__(self) -> EstopListener:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- health -----------------------------------------------------------------
    def problem(self) -> str:
        """Why the listener cannot stop the robot ("" while it serves, or after ``stop``).

        Non-empty when its thread has ended or its loop has not come round for
        ``STALL_S``; the app makes this a runtime fault (the robot holds) and a
        ``degraded`` reason in ``/api/health``.
        """
        if self._stop.is_set() or self._thread is None:
            return ""
        if not self._thread.is_alive():
            return f"reserved e-stop listener on port {self.port} stopped: {self.failure or 'thread ended'}"
        if time.monotonic() - self._beat_s > STALL_S:
            return f"reserved e-stop listener on port {self.port} not responding for over {STALL_S:g} s"
        return ""

    # -- the loop ---------------------------------------------------------------
    def _serve(self) -> None:
        assert self._sock is not None
        selector = selectors.DefaultSelector()
        selector.register(self._sock, selectors.EVENT_READ, "listen")
        selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        pending: dict[socket.socket, _Pending] = {}  # insertion order: oldest first
        try:
            while not self._stop.is_set():
                self._beat_s = time.monotonic()
                try:
                    self._round(selector, pending)
                except Exception as exc:  # noqa: BLE001 - a bug in one round must not end the door
                    self.errors += 1
                    self._warn(f"e-stop listener round failed ({type(exc).__name__}: {exc}); going on")
                    time.sleep(ERROR_PAUSE_S)
        except BaseException as exc:
            self.failure = f"{type(exc).__name__}: {exc}"
            log.exception("e-stop listener stopped")
        finally:
            for p in list(pending.values()):
                self._close(selector, pending, p)
            selector.close()

    def _round(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending]) -> None:
        """One select: read the clients that have data (before accepting, so a newcomer cannot
        evict a connection whose request is already here), accept, drop the late."""
        now = time.monotonic()
        timeout = min((p.deadline_s for p in pending.values()), default=now + 1.0) - now
        accept = False
        for key, _events in selector.select(min(1.0, max(0.0, timeout))):
            if key.data == "listen":
                accept = True
            elif key.data == "wake":
                self._stop.set()
                return
            else:
                p = pending.get(key.fileobj)  # type: ignore[call-overload]
                if p is not None:  # else: already closed in this round
                    self._guarded(self._read, selector, pending, p)
        if accept:
            self._accept(selector, pending)
        now = time.monotonic()
        for p in [p for p in pending.values() if p.deadline_s <= now]:
            self._drop(selector, pending, p)

    def _guarded(self, handler: Callable[..., None], selector: selectors.BaseSelector,
                 pending: dict[socket.socket, _Pending], p: _Pending) -> None:
        """``handler(selector, pending, p)``; an error is that connection's end, never the loop's."""
        try:
            handler(selector, pending, p)
        except Exception as exc:  # noqa: BLE001 - one client's trouble is only its own
            self.errors += 1
            self._warn(f"e-stop listener dropped a client after an error ({type(exc).__name__}: {exc})")
            self._drop(selector, pending, p)

    def _warn(self, message: str) -> None:
        now = time.monotonic()
        if now - self._warned_s >= WARN_PERIOD_S:
            log.warning("%s (%d errors so far)", message, self.errors)
            self._warned_s = now

    def _accept(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending]) -> None:
        """Accept up to half the budget per round and read each newcomer at once: a client that
        sent its request with its connection is answered before anyone can evict it."""
        assert self._sock is not None
        for _ in range(max(1, self.max_clients // 2)):
            try:
                conn, peer = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:  # e.g. out of descriptors: try again next round
                self._warn(f"e-stop listener could not accept: {exc}")
                return
            if len(pending) >= self.max_clients:
                self._drop(selector, pending, next(iter(pending.values())))
            p = _Pending(conn, peer, time.monotonic() + self.deadline_s)
            try:
                conn.setblocking(False)
                pending[conn] = p
                selector.register(conn, selectors.EVENT_READ, "client")
            except (OSError, ValueError) as exc:
                self._warn(f"e-stop listener could not watch a client: {exc}")
                self._drop(selector, pending, p)
                continue
            self._guarded(self._read, selector, pending, p)

    def _read(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
              p: _Pending) -> None:
        if p.sock not in pending:
            return
        try:
            data = p.sock.recv(MAX_REQUEST_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(selector, pending, p)
            return
        p.received += len(data)
        if p.received > MAX_REQUEST_BYTES:
            self._answer(selector, pending, p, 413, error_body(
                ["body"], f"request over {MAX_REQUEST_BYTES} bytes", "too_large"))
            return
        p.parser.receive_data(data)
        try:
            event = p.parser.next_event()
        except h11.RemoteProtocolError as exc:
            self._answer(selector, pending, p, 400, error_body(["request"], str(exc), "bad_request"))
            return
        if event is h11.NEED_DATA:
            return
        if not isinstance(event, h11.Request):
            self._answer(selector, pending, p, 400, error_body(["request"], "not a request",
                                                               "bad_request"))
            return
        status, body = self._handle(event, p.peer)
        self._answer(selector, pending, p, status, body)

    def _handle(self, request: h11.Request, peer: tuple[Any, ...]) -> tuple[int, bytes]:
        target = request.target.decode("latin-1")
        path, _, query = target.partition("?")
        method = request.method.decode("latin-1").upper()
        scope = {"type": "http", "method": method, "path": path,
                 "query_string": query.encode("latin-1"),
                 "headers": [(bytes(k).lower(), bytes(v)) for k, v in request.headers],
                 "client": (str(peer[0]), int(peer[1]))}
        refusal = self.policy.refusal(scope)
        if refusal is not None:
            log.warning("e-stop listener refused %s %s: %s", method, path, refusal.message)
            return refusal.status, error_body(refusal.loc, refusal.message, refusal.kind)
        if path not in ESTOP_PATHS:
            return 404, error_body(["path"], f"only POST {sorted(ESTOP_PATHS)} here", "not_found")
        if method != "POST":
            return 405, error_body(["method"], "the e-stop is POST", "method_not_allowed")
        self.runtime.estop(ESTOP_REASON)
        gov = self.runtime.governor
        log.warning("e-stop latched through the reserved listener (client %s)", peer[0])
        return 200, json.dumps({"estop": gov.estopped, "reason": gov.estop_reason,
                                "on_hold": gov.on_hold}).encode()

    def _answer(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
                p: _Pending, status: int, body: bytes) -> None:
        self.answered[status] = self.answered.get(status, 0) + 1
        try:  # never blocks: the answer is far smaller than a socket's send buffer
            p.sock.send(_response(status, body))
        except OSError:
            pass
        self._close(selector, pending, p)

    def _drop(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
              p: _Pending) -> None:
        self.dropped += 1
        self._close(selector, pending, p)

    @staticmethod
    def _close(selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
               p: _Pending) -> None:
        pending.pop(p.sock, None)
        try:
            selector.unregister(p.sock)
        except (KeyError, ValueError, OSError):
            pass
        try:
            p.sock.close()
        except OSError:
            pass
