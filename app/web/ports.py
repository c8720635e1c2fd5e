"""Port checks of ``peekpass serve`` and ``peekpass replay``: a taken port is one line, exit 2.

``peekpass serve`` opens up to four listening ports (the API, the viser 3D
view's gate, the reserved e-stop listener and, when asked, Foxglove's live
WebSocket). ``check_ports`` binds each of them for a moment before anything
starts, all at once (so two settings naming one port are caught too), and
raises a ``UsageError`` naming the port and the flag or variable that moves
it instead of letting a viser traceback and uvicorn's own error through.
``serve_bound`` is ``peekpass replay``'s server: its socket is bound before
the URL is printed, then handed to uvicorn.
"""

from __future__ import annotations

import errno
import socket
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any

from app.settings import Settings
from experiments.errors import UsageError

__all__ = ["PortUse", "check_ports", "listen", "serve_bound", "serve_ports"]


@dataclass(frozen=True)
class PortUse:
    """One listening port a command needs.

    Attributes:
        what: what listens there, for the message (e.g. ``"the dashboard (API)"``).
        host: bind address.
        port: port number (0: a free one, never taken).
        change: how to choose another (e.g. ``"--port or PEEKPASS_PORT"``).
    """

    what: str
    host: str
    port: int
    change: str


def serve_ports(settings: Settings) -> list[PortUse]:
    """The ports ``peekpass serve`` with ``settings`` listens on, API first."""
    uses = [PortUse("the dashboard (API)", settings.host, settings.port, "--port or PEEKPASS_PORT")]
    if settings.viser:
        uses.append(PortUse("the 3D view (viser)", settings.viser_host, settings.viser_port,
                            "--viser-port or PEEKPASS_VISER_PORT"))
    if settings.estop_listener:
        uses.append(PortUse("the reserved e-stop listener", settings.estop_host, settings.estop_port,
                            "--estop-port or PEEKPASS_ESTOP_PORT"))
    if settings.foxglove_port is not None:
        uses.append(PortUse("Foxglove live", "127.0.0.1", settings.foxglove_port,
                            "--foxglove-port or PEEKPASS_FOXGLOVE_PORT"))
    return uses


def _bound(use: PortUse) -> socket.socket:
    """A socket bound to ``use`` (address reuse on, as uvicorn and asyncio bind).

    Raises: UsageError when the port is taken or the address cannot be bound.
    """
    host = use.host.strip("[]")
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host, use.port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)[0]
    except socket.gaierror as exc:
        raise UsageError(f"cannot bind {use.what} to {use.host}: {exc.strerror}") from None
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError as exc:
        sock.close()
        reason = "is in use" if exc.errno == errno.EADDRINUSE \
            else f"cannot be bound ({exc.strerror})"
        raise UsageError(f"port {use.port} on {use.host} for {use.what} {reason}: "
                         f"choose another with {use.change}") from None
    return sock


def check_ports(uses: list[PortUse]) -> None:
    """Bind every fixed port of ``uses`` together for a moment, then let go.

    Raises: UsageError, one line naming the first port that is taken (or named twice)
        and the flag or variable that changes it.
    """
    with ExitStack() as held:
        for i, use in enumerate(uses):
            if use.port == 0:
                continue
            if any(_overlap(use, earlier) for earlier in uses[:i]):
                raise UsageError(f"port {use.port} on {use.host} for {use.what} is in use: "
                                 f"choose another with {use.change}")
            held.enter_context(_bound(use))


def _overlap(a: PortUse, b: PortUse) -> bool:
    """Two uses that cannot both listen: one port on one address (or on a wildcard one)."""
    wildcard = ("0.0.0.0", "::", "[::]", "")
    return a.port == b.port and (a.host == b.host or a.host in wildcard or b.host in wildcard)


def listen(use: PortUse, backlog: int = 128) -> socket.socket:
    """A listening socket on ``use`` for uvicorn (``Server.run(sockets=...)``).

    Raises: UsageError when the port is taken (see ``check_ports``).
    """
    sock = _bound(use)
    sock.listen(backlog)
    return sock



def serve_bound(app: Any, use: PortUse, announce: Callable[[int], None]) -> None:
    """Bind ``use``, call ``announce(port)`` (the socket listens: what it prints is served), serve ``app``.

    Raises: UsageError when the port is taken, before anything is announced.
    """
    import uvicorn

    sock = listen(use)
    announce(int(sock.getsockname()[1]))
    uvicorn.Server(uvicorn.Config(app, log_level="warning")).run(sockets=[sock])
