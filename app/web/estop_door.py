"""The reserved e-stop's door: the loop that accepts, reads and answers its connections.

``app.web.estop_listener`` runs this loop in a process of its own, so nothing the
server's process does (an HTTP server busy with a slowloris attack, a planner
tick, the GIL they share) slows its accepting: a connect flood that outpaces
the accept loop fills the kernel's accept queue, and a real e-stop's SYN is then
dropped and retried a second later. This module imports only what the loop
needs (h11, the API's access policy), so the process starts quickly.

The loop's budget is small and fixed: at most ``MAX_CLIENTS`` connections at
once (a newcomer evicts the oldest unfinished one, so idle connections cannot
lock it), ``REQUEST_DEADLINE_S`` to deliver the request, ``MAX_REQUEST_BYTES``
per request, one request per connection. Each round reads the clients with
data before it accepts (and reads each newcomer at once), so a request that
came with its connection is answered before a flood can evict it; a connection
that is already gone costs a close; an error on one connection closes that
connection only.

A valid e-stop request is passed to ``estop``, a callable that latches the
e-stop in the robot's process and returns the answer to send (in the door's
process, ``ask_owner`` asks over a pipe and waits at most ``CONFIRM_S``).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import selectors
import signal
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import h11

from app.web.security import AccessPolicy, error_body

log = logging.getLogger(__name__)

#: request paths that e-stop the robot
ESTOP_PATHS = frozenset({"/estop", "/api/estop"})
#: connections handled at once; a newcomer beyond this evicts the oldest
MAX_CLIENTS = 64
#: connections accepted per round at most (then the clients with data are read again)
ACCEPT_BATCH = 256
#: a connection must deliver its whole request within this [s]
REQUEST_DEADLINE_S = 2.0
#: largest request head accepted [bytes]
MAX_REQUEST_BYTES = 4096
#: the robot's process must confirm a latched e-stop within this, or the answer is 503 [s]
CONFIRM_S = 1.0
#: pause after an unexpected error in a round, so a repeating one cannot spin [s]
ERROR_PAUSE_S = 0.01
#: at most one warning per this many seconds [s]
WARN_PERIOD_S = 10.0
#: the statuses the door answers with, in the order of ``DoorStats.answered``
STATUSES = (200, 400, 401, 403, 404, 405, 413, 421, 503)

#: ``estop(peer_host)``: latch the e-stop, return the answer's status and JSON body
EstopCall = Callable[[str], tuple[int, bytes]]


@dataclass
class DoorStats:
    """Counters the door writes and its owner reads, in memory both processes share.

    Attributes:
        answered: requests answered, one count per status of ``STATUSES``.
        dropped: connections closed unanswered (deadline passed, evicted, or gone).
        errors: per-connection or per-round errors survived.
        beat_s: ``time.monotonic()`` at the start of the loop's latest round.
    """

    answered: Any = field(default_factory=lambda: multiprocessing.RawArray("q", len(STATUSES)))
    dropped: Any = field(default_factory=lambda: multiprocessing.RawValue("q", 0))
    errors: Any = field(default_factory=lambda: multiprocessing.RawValue("q", 0))
    beat_s: Any = field(default_factory=lambda: multiprocessing.RawValue("d", time.monotonic()))

    def by_status(self) -> dict[int, int]:
        """The requests answered, by status code (statuses never answered left out)."""
        return {s: int(n) for s, n in zip(STATUSES, self.answered, strict=True) if n}

    def count(self, status: int) -> None:
        self.answered[STATUSES.index(status) if status in STATUSES else STATUSES.index(503)] += 1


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
              421: "Misdirected Request", 503: "Service Unavailable"}.get(status, "Error")
    extra = 'WWW-Authenticate: Bearer realm="peekpass"\r\n' if status == 401 else ""
    head = (f"HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n{extra}\r\n")
    return head.encode("latin-1") + body


class EstopDoor:
    """The accept-read-answer loop on a listening socket (``serve`` runs it until ``wake`` is readable).

    Args:
        sock: the bound, listening, non-blocking socket.
        policy: the API's access policy.
        estop: latches the e-stop for a valid request; returns the answer.
        stats: where the counters go.
        wake: anything with ``fileno``; once readable (data or its end), ``serve`` returns.
        max_clients: connections handled at once.
        deadline_s: time a connection has to deliver its request [s].
    """

    def __init__(self, sock: socket.socket, policy: AccessPolicy, estop: EstopCall, stats: DoorStats,
                 wake: Any, *, max_clients: int = MAX_CLIENTS,
                 deadline_s: float = REQUEST_DEADLINE_S) -> None:
        self.sock = sock
        self.policy = policy
        self.estop = estop
        self.stats = stats
        self.wake = wake
        self.max_clients = max_clients
        self.deadline_s = deadline_s
        self._warned_s = -float("inf")

    def serve(self) -> None:
        """Run rounds until ``wake`` is readable; an exception in a round is survived."""
        selector = selectors.DefaultSelector()
        selector.register(self.sock, selectors.EVENT_READ, "listen")
        selector.register(self.wake, selectors.EVENT_READ, "wake")
        pending: dict[socket.socket, _Pending] = {}  # insertion order: oldest first
        try:
            while True:
                self.stats.beat_s.value = time.monotonic()
                try:
                    if not self._round(selector, pending):
                        return
                except Exception as exc:  # noqa: BLE001 - a bug in one round must not end the door
                    self.stats.errors.value += 1
                    self._warn(f"e-stop listener round failed ({type(exc).__name__}: {exc}); going on")
                    time.sleep(ERROR_PAUSE_S)
        finally:
            for p in list(pending.values()):
                self._close(selector, pending, p)
            selector.close()

    def _round(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending]) -> bool:
        """One select: read the clients that have data (before accepting, so a newcomer cannot
        evict a connection whose request is already here), accept, drop the late. False: woken."""
        now = time.monotonic()
        timeout = min((p.deadline_s for p in pending.values()), default=now + 1.0) - now
        accept = False
        for key, _events in selector.select(min(1.0, max(0.0, timeout))):
            if key.data == "listen":
                accept = True
            elif key.data == "wake":
                return False
            else:
                p = pending.get(key.fileobj)  # type: ignore[call-overload]
                if p is not None:  # else: already closed in this round
                    self._guarded(self._read, selector, pending, p)
        if accept:
            self._accept(selector, pending)
        now = time.monotonic()
        for p in [p for p in pending.values() if p.deadline_s <= now]:
            self._drop(selector, pending, p)
        return True

    def _guarded(self, handler: Callable[..., None], selector: selectors.BaseSelector,
                 pending: dict[socket.socket, _Pending], p: _Pending, *args: Any) -> None:
        """``handler(selector, pending, p, *args)``; an error is that connection's end, never the loop's."""
        try:
            handler(selector, pending, p, *args)
        except Exception as exc:  # noqa: BLE001 - one client's trouble is only its own
            self.stats.errors.value += 1
            self._warn(f"e-stop listener dropped a client after an error ({type(exc).__name__}: {exc})")
            self._drop(selector, pending, p)

    def _warn(self, message: str) -> None:
        now = time.monotonic()
        if now - self._warned_s >= WARN_PERIOD_S:
            log.warning("%s (%d errors so far)", message, self.stats.errors.value)
            self._warned_s = now

    def _accept(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending]) -> None:
        """Accept up to ``ACCEPT_BATCH`` per round and read each newcomer at once: a client that
        sent its request with its connection is answered before anyone can evict it, and one
        that is already gone (a flood's closed connection) costs a close, nothing more."""
        for _ in range(ACCEPT_BATCH):
            try:
                conn, peer = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:  # e.g. out of descriptors: try again next round
                self._warn(f"e-stop listener could not accept: {exc}")
                return
            data = _receive(conn)
            if data == b"":
                self.stats.dropped.value += 1
                conn.close()
                continue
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
            if data is not None:
                self._guarded(self._consume, selector, pending, p, data)

    def _read(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
              p: _Pending) -> None:
        if p.sock not in pending:
            return
        data = _receive(p.sock)
        if data is not None:
            self._consume(selector, pending, p, data)

    def _consume(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
                 p: _Pending, data: bytes) -> None:
        """Feed ``data`` to ``p``'s parser; answer once a whole request is in (``b""``: gone)."""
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
        return self.estop(str(peer[0]))

    def _answer(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
                p: _Pending, status: int, body: bytes) -> None:
        self.stats.count(status)
        try:  # never blocks: the answer is far smaller than a socket's send buffer
            p.sock.send(_response(status, body))
        except OSError:
            pass
        self._close(selector, pending, p)

    def _drop(self, selector: selectors.BaseSelector, pending: dict[socket.socket, _Pending],
              p: _Pending) -> None:
        self.stats.dropped.value += 1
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


def _receive(sock: socket.socket) -> bytes | None:
    """What the client has sent so far, without waiting: ``None`` for nothing yet, ``b""`` for a
    connection that is gone."""
    try:
        return sock.recv(MAX_REQUEST_BYTES, socket.MSG_DONTWAIT)
    except (BlockingIOError, InterruptedError):
        return None
    except OSError:
        return b""


def ask_owner(owner: Connection, peer_host: str) -> tuple[int, bytes]:
    """Ask the robot's process over ``owner`` to latch the e-stop; its answer, or 503 when it
    does not confirm within ``CONFIRM_S``."""
    owner.send(("estop", peer_host))
    if owner.poll(CONFIRM_S):
        return 200, owner.recv()
    return 503, error_body(["estop"], f"the robot's process did not confirm the e-stop within "
                                      f"{CONFIRM_S:g} s", "unavailable")


def run_door(sock: socket.socket, owner: Connection, stop: Connection, policy: AccessPolicy,
             stats: DoorStats, max_clients: int, deadline_s: float) -> None:
    """The door's process: serve until ``stop`` is readable (or closed), then end.

    An exception that ends the loop is sent over ``owner`` (``("failed", text)``)
    before the process exits, so the owner can say why.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the server's: it stops the door
    door = EstopDoor(sock, policy, lambda host: ask_owner(owner, host), stats, stop,
                     max_clients=max_clients, deadline_s=deadline_s)
    try:
        door.serve()
    except BaseException as exc:
        try:
            owner.send(("failed", f"{type(exc).__name__}: {exc}"))
        except OSError:
            pass
        raise


def latched_answer(estopped: bool, reason: str, on_hold: bool) -> bytes:
    """The JSON body of a 200 answer: the governor's e-stop state after the latch."""
    return json.dumps({"estop": estopped, "reason": reason, "on_hold": on_hold}).encode()
