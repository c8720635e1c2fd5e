"""viser on a Unix socket: its server bound where only this user can connect, no TCP port.

viser (the 3D view of the peek-and-pass planner, Sharma & How, "Look Before
You Leap") binds the host and port it is given through
``websockets.asyncio.server.serve``, with no way to pass a socket of its own.
``viser_on_unix_socket`` makes the one call viser's start-up makes go to a
Unix socket instead: for the time ``viser.ViserServer(host=UNIX_HOST, ...)``
takes to bind, ``serve`` called with the host ``UNIX_HOST`` serves the given
path (``websockets``' own ``unix=True`` form); any other call is passed on
untouched. The socket lives in a fresh folder readable only by this user
(``private_socket_path``), so only ``app.web.viz.gate.AccessGate`` (and this
user's own processes) can reach viser.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import websockets.asyncio.server

#: the host viser is given; ``serve`` binds the Unix socket for it (viser prints it in its
#: start-up banner, with a meaningless port: the way in is the gate)
UNIX_HOST = "private-unix-socket"

_PATCH_LOCK = threading.Lock()


def private_socket_path() -> Path:
    """A socket path in a new folder of mode 0700 (``tempfile.mkdtemp``); remove it with
    ``remove_socket_folder``."""
    return Path(tempfile.mkdtemp(prefix="peekpass-viser-")) / "viser.sock"


def remove_socket_folder(path: Path) -> None:
    """Remove the folder ``private_socket_path`` made (and the socket in it)."""
    shutil.rmtree(path.parent, ignore_errors=True)


@contextlib.contextmanager
def viser_on_unix_socket(path: Path) -> Iterator[str]:
    """While inside, a websockets server asked for host ``UNIX_HOST`` listens on ``path``.

    Yields: the host to give ``viser.ViserServer`` (``UNIX_HOST``).
    """
    original = websockets.asyncio.server.serve

    def serve(handler: Any, host: Any = None, port: Any = None, **kwargs: Any) -> Any:
        if host == UNIX_HOST:
            return original(handler, unix=True, path=str(path), **kwargs)
        return original(handler, host, port, **kwargs)

    with _PATCH_LOCK:
        websockets.asyncio.server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield UNIX_HOST
        finally:
            websockets.asyncio.server.serve = original  # type: ignore[misc]
