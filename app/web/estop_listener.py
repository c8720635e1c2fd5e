"""The reserved e-stop: a minimal listener of its own that no load on the HTTP server can starve.

The peek-and-pass planner (Sharma & How, "Look Before You Leap") drives a fast
robot near people, so stopping it must work even while the dashboard server
is busy or under attack (slowloris connections, a request flood). This
listener has its own socket (``PEEKPASS_ESTOP_HOST``, ``PEEKPASS_ESTOP_PORT``,
loopback by default), served by ``app.web.estop_door``'s loop in a process of its
own (nothing in the server's process can slow its accepting), and knows one
request::

    POST /estop HTTP/1.1            (``/api/estop`` is accepted as well)
    Host: 127.0.0.1:8001
    Authorization: Bearer <token>   (when PEEKPASS_TOKEN is set)

The door's process passes a valid request over a pipe to a thread here that
calls ``Runtime.estop``, the method behind ``POST /api/estop``, and the door
answers ``{"estop": true, ...}`` once it is latched. Access follows
``AccessPolicy.refusal``, the API's own rules (token, Origin, Host); the door's
budget and loop are described in ``app.web.estop_door``. The kernel hands the door a
connection only once it carries data (``TCP_DEFER_ACCEPT``), so a flood of
silent connections never fills its accept queue. Should the process or the
thread end, or the loop stall, ``problem()`` says so: the app turns it into a
runtime fault (the robot stops and holds) and a ``degraded`` reason in
``/api/health``.

This is a software e-stop: it stops the commands the robot is sent, it does not
cut motor power (see docs/HARDWARE.md for the hardware e-stop).
"""

from __future__ import annotations

import logging
import multiprocessing
import socket
import threading
import time
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

from app.runtime.loop import Runtime
from app.web.estop_door import (
    ESTOP_PATHS,
    MAX_CLIENTS,
    MAX_REQUEST_BYTES,
    REQUEST_DEADLINE_S,
    DoorStats,
    latched_answer,
    run_door,
)
from app.web.security import AccessPolicy

__all__ = ["ESTOP_PATHS", "ESTOP_REASON", "MAX_CLIENTS", "MAX_REQUEST_BYTES", "EstopListener"]

log = logging.getLogger(__name__)

#: connections the kernel queues for accept (it clamps this to net.core.somaxconn)
BACKLOG = 4096
#: a connection waits in the kernel until its first data for this long [s] (TCP_DEFER_ACCEPT)
DEFER_ACCEPT_S = 2
#: the loop has not come round for this long: reported as a fault [s]
STALL_S = 5.0
#: how long ``stop`` waits for the door's process to end before killing it [s]
STOP_WAIT_S = 2.0
#: reason latched in the governor
ESTOP_REASON = "operator e-stop (reserved listener)"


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
        self.stats = DoorStats()
        #: why the door ended, when it did without ``stop``
        self.failure = ""
        #: the door's process, once started
        self.process: BaseProcess | None = None
        self._owner: Connection | None = None
        self._stop_w: Connection | None = None
        self._relay: threading.Thread | None = None
        self._stopping = threading.Event()

    @property
    def answered(self) -> dict[int, int]:
        """Requests answered, by status code (for tests and logs)."""
        return self.stats.by_status()

    @property
    def dropped(self) -> int:
        """Connections closed unanswered (deadline passed, evicted, or gone)."""
        return int(self.stats.dropped.value)

    @property
    def errors(self) -> int:
        """Per-connection or per-round errors the door survived."""
        return int(self.stats.errors.value)

    def start(self) -> EstopListener:
        """Bind, start the door's process and the thread that latches what it passes on.

        Raises:
            OSError: the address cannot be bound (e.g. the port is in use).
        """
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            # the kernel hands over a connection only once it carries data (or its end), so
            # silent connections of a flood never fill the accept queue and drop a real SYN
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_DEFER_ACCEPT, DEFER_ACCEPT_S)
            sock.bind((self.host.strip("[]"), self.port))
            sock.listen(BACKLOG)
            sock.setblocking(False)
            self.port = int(sock.getsockname()[1])
            ctx = multiprocessing.get_context("spawn")
            self._owner, door_end = ctx.Pipe()
            stop_r, self._stop_w = ctx.Pipe(duplex=False)
            self.stats.beat_s.value = time.monotonic()
            self.process = ctx.Process(
                target=run_door, name="peekpass-estop", daemon=True,
                args=(sock, door_end, stop_r, self.policy, self.stats, self.max_clients, self.deadline_s))
            self.process.start()
        finally:
            sock.close()  # the door's process has its own copy
        door_end.close()
        stop_r.close()
        self._relay = threading.Thread(target=self._latch_loop, name="peekpass-estop-relay", daemon=True)
        self._relay.start()
        return self

    def stop(self) -> None:
        """End the door's process (killed after ``STOP_WAIT_S``) and the relay thread."""
        self._stopping.set()
        if self._stop_w is not None:
            self._stop_w.close()  # the door sees the pipe's end and returns
        if self.process is not None:
            self.process.join(timeout=STOP_WAIT_S)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout=STOP_WAIT_S)
        if self._relay is not None:
            self._relay.join(timeout=STOP_WAIT_S)
        if self._owner is not None:
            self._owner.close()

    def __enter__(self) -> EstopListener:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- the robot's side of the pipe ------------------------------------------------
    def _latch_loop(self) -> None:
        """Latch each e-stop the door passes on and send back the governor's state; ends with the door."""
        assert self._owner is not None
        while True:
            try:
                kind, arg = self._owner.recv()
            except (EOFError, OSError):
                return  # the door's process has ended
            if kind == "failed":
                self.failure = arg
                continue
            self.runtime.estop(ESTOP_REASON)
            gov = self.runtime.governor
            log.warning("e-stop latched through the reserved listener (client %s)", arg)
            try:
                self._owner.send(latched_answer(gov.estopped, gov.estop_reason, gov.on_hold))
            except OSError:
                return

    # -- health -----------------------------------------------------------------
    def problem(self) -> str:
        """Why the listener cannot stop the robot ("" while it serves, or after ``stop``).

        Non-empty when the door's process or the relay thread has ended, or the
        door's loop has not come round for ``STALL_S``; the app makes this a
        runtime fault (the robot holds) and a ``degraded`` reason in
        ``/api/health``.
        """
        if self._stopping.is_set() or self.process is None:
            return ""
        if not self.process.is_alive():
            why = self.failure or f"its process exited with code {self.process.exitcode}"
            return f"reserved e-stop listener on port {self.port} stopped: {why}"
        if self._relay is not None and not self._relay.is_alive():
            return f"reserved e-stop listener on port {self.port} stopped: its relay thread ended"
        if time.monotonic() - self.stats.beat_s.value > STALL_S:
            return f"reserved e-stop listener on port {self.port} not responding for over {STALL_S:g} s"
        return ""
