"""The access gate: the API's access rules in front of the viser 3D view and the Foxglove live server.

viser (the 3D view of the peek-and-pass planner, Sharma & How, "Look Before You
Leap") serves its page and its WebSocket on one port and offers no hook to look
at a connection's headers, so on its own it takes GUI updates (the risk
sliders) from any page in the operator's browser. ``VizScene`` therefore binds
viser to a Unix socket in a private folder (no TCP port at all) and puts this
gate on the configured ``PEEKPASS_VISER_HOST:PEEKPASS_VISER_PORT``. The
Foxglove SDK's live server has no such hook either; it listens on an internal
loopback port and a gate serves ``PEEKPASS_FOXGLOVE_PORT``
(``app.web.recordings``). Each gate:

- it reads each connection's request head (at most ``MAX_HEAD_BYTES``, within
  ``HEAD_TIMEOUT_S``), decides with ``AccessPolicy.refusal`` exactly as the API
  does (Host, Origin, token: a WebSocket needs the ``peekpass_token`` cookie,
  which the API's sign-in sets and browsers send to every port of the host,
  or ``?token=``), and answers a refusal itself with the API's JSON error;
- ``GET /?token=<token>`` signs a browser in here too (cookie, then ``/``);
- an admitted connection is piped to viser unchanged, byte for byte, both
  ways, one request per connection (viser answers plain HTTP with
  ``Connection: close``);
- at most ``MAX_CLIENTS`` connections at once; more are closed at accept.

What stays open: the Foxglove server's internal port is reachable by processes
on the robot's computer (loopback only, a new free port at every start; the
SDK cannot listen anywhere else). viser's socket is reachable only by the
server's own user (the folder is 0700).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from typing import Any

import h11

from app.web.security import AccessPolicy, error_body

log = logging.getLogger(__name__)

#: largest request head read before deciding [bytes]
MAX_HEAD_BYTES = 16 * 1024
#: a connection must deliver its request head within this [s]
HEAD_TIMEOUT_S = 5.0
#: connections piped at once (the page opens a few, each viewer one WebSocket)
MAX_CLIENTS = 64
#: bytes per read when piping [bytes]
CHUNK_BYTES = 64 * 1024

_REASONS = {303: "See Other", 400: "Bad Request", 401: "Unauthorized", 403: "Forbidden",
            421: "Misdirected Request", 502: "Bad Gateway", 503: "Service Unavailable"}


def _answer(status: int, body: bytes = b"", extra: str = "") -> bytes:
    head = (f"HTTP/1.1 {status} {_REASONS.get(status, 'Error')}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n"
            f"Connection: close\r\n{extra}\r\n")
    return head.encode("latin-1") + body


def _scope(request: h11.Request, peer: Any) -> dict[str, Any]:
    """The ASGI-style scope ``AccessPolicy.refusal`` decides on."""
    headers = [(bytes(k).lower(), bytes(v)) for k, v in request.headers]
    upgrade = dict(headers).get(b"upgrade", b"").lower() == b"websocket"
    path, _, query = request.target.decode("latin-1").partition("?")
    client = (str(peer[0]), int(peer[1])) if peer else None
    return {"type": "websocket" if upgrade else "http",
            "method": request.method.decode("latin-1").upper(), "path": path,
            "query_string": query.encode("latin-1"), "headers": headers, "client": client}


class AccessGate:
    """An access-checking TCP proxy, in its own thread and event loop.

    Args:
        policy: the API's access policy.
        host: public bind address.
        port: public port (0: a free one, see ``port`` after ``start``).
        upstream: where admitted connections go: a Unix socket's path, or a port on 127.0.0.1.
        name: what is behind the gate, for the 502 answer when it is not there.
    """

    def __init__(self, policy: AccessPolicy, host: str, port: int, upstream: str | int,
                 name: str = "the 3D view") -> None:
        self.policy = policy
        self.host = host
        self.port = port
        self.upstream = upstream
        self.name = name
        #: connections refused, by status code (for tests and logs)
        self.refused: dict[int, int] = {}
        self._open = 0
        self._loop = asyncio.new_event_loop()
        self._thread: threading.Thread | None = None
        self._server: asyncio.Server | None = None

    def start(self) -> AccessGate:
        """Bind and serve (callable from inside another running event loop, e.g. a lifespan).

        Raises:
            OSError: the public address cannot be bound.
        """
        self._thread = threading.Thread(target=self._loop.run_forever, name="peekpass-access-gate",
                                        daemon=True)
        self._thread.start()

        async def bind() -> asyncio.Server:
            return await asyncio.start_server(self._handle, self.host.strip("[]"), self.port,
                                              limit=MAX_HEAD_BYTES)

        try:
            self._server = asyncio.run_coroutine_threadsafe(bind(), self._loop).result(timeout=10.0)
        except BaseException:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=2.0)
            raise
        self.port = int(self._server.sockets[0].getsockname()[1])
        return self

    def stop(self) -> None:
        if self._server is None:
            return
        server = self._server

        async def close() -> None:
            server.close()
            for task in [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]:
                task.cancel()

        with contextlib.suppress(RuntimeError, TimeoutError):
            asyncio.run_coroutine_threadsafe(close(), self._loop).result(timeout=2.0)
        self._loop.call_soon_threadsafe(self._loop.stop)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._server = None

    # -- one connection ---------------------------------------------------------------
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._open >= MAX_CLIENTS:
            await self._refuse(writer, 503, ["connection"], "too many viewer connections", "busy")
            return
        self._open += 1
        try:
            await self._admit_and_pipe(reader, writer)
        finally:
            self._open -= 1
            writer.close()

    async def _admit_and_pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError, OSError):
            return
        parser = h11.Connection(h11.SERVER, max_incomplete_event_size=MAX_HEAD_BYTES)
        parser.receive_data(head)
        try:
            request = parser.next_event()
        except h11.RemoteProtocolError as exc:
            await self._refuse(writer, 400, ["request"], str(exc), "bad_request")
            return
        if not isinstance(request, h11.Request):
            await self._refuse(writer, 400, ["request"], "incomplete request", "bad_request")
            return
        scope = _scope(request, writer.get_extra_info("peername"))
        refusal = self.policy.refusal(scope)
        if refusal is not None:
            log.warning("%s gate refused %s %s: %s", self.name, scope["type"], scope["path"], refusal.message)
            await self._refuse(writer, refusal.status, refusal.loc, refusal.message, refusal.kind)
            return
        if scope["type"] == "http" and self.policy.signs_in(scope):
            writer.write(_answer(303, extra=f"Location: /\r\nSet-Cookie: {self.policy.session_cookie()}\r\n"))
            await writer.drain()
            return
        try:
            if isinstance(self.upstream, str):
                up_reader, up_writer = await asyncio.open_unix_connection(self.upstream)
            else:
                up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream)
        except OSError:
            await self._refuse(writer, 502, ["upstream"], f"{self.name} is not running", "unavailable")
            return
        up_writer.write(head)
        pipes = [asyncio.create_task(self._pipe(reader, up_writer)),
                 asyncio.create_task(self._pipe(up_reader, writer))]
        try:
            await asyncio.wait(pipes, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in pipes:
                task.cancel()
            up_writer.close()

    @staticmethod
    async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        with contextlib.suppress(OSError, asyncio.IncompleteReadError):
            while chunk := await reader.read(CHUNK_BYTES):
                writer.write(chunk)
                await writer.drain()

    async def _refuse(self, writer: asyncio.StreamWriter, status: int, loc: list[str],
                      message: str, kind: str) -> None:
        self.refused[status] = self.refused.get(status, 0) + 1
        extra = 'WWW-Authenticate: Bearer realm="peekpass"\r\n' if status == 401 else ""
        with contextlib.suppress(OSError):
            writer.write(_answer(status, error_body(loc, message, kind), extra))
            await writer.drain()
        writer.close()
