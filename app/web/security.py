"""Access control for the dashboard server: bind check, token, Origin and Host checks.

The server drives a fast robot near people (the peek-and-pass planner of
Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways"), so who may command it matters more
than who may watch it. The rules, enforced by one ASGI middleware
(``AccessControl``) in front of every route:

- Binding any address that is not loopback needs a token (``PEEKPASS_TOKEN``):
  ``check_bind`` refuses otherwise and says why. A token, wherever it is
  used, must look random (``token_weakness``: at least ``MIN_TOKEN_CHARS``
  printable characters without spaces, ``MIN_TOKEN_DISTINCT`` distinct ones,
  and ``MIN_TOKEN_BITS`` bits by its character statistics). The viser 3D view
  has no access control of its own: it listens on an internal loopback port
  behind ``app.web.viz.gate``, which applies these same rules.
- With a token set, every mutating request (anything but GET/HEAD/OPTIONS)
  and every WebSocket must carry it. REST: ``Authorization: Bearer <token>``
  or ``X-Peekpass-Token: <token>``; WebSockets: ``?token=<token>`` or the
  ``peekpass_token`` cookie. Tokens are compared with
  ``secrets.compare_digest``. Read-only routes stay open to loopback clients
  only; other clients need the token for them too.
- A browser signs in by opening ``/?token=<token>`` once: the page answer sets
  the token as an HttpOnly, SameSite=Strict cookie, which REST calls and the
  stream then carry (for changes, only together with a same-origin ``Origin``).
- A request that carries an ``Origin`` header (every browser WebSocket and
  cross-site form or fetch) must come from the server's own origin or an
  allowed one, so another web page cannot drive the robot through the
  operator's browser.
- The ``Host`` header is checked in every mode, which stops DNS-rebinding
  pages: without a token it must name the loopback host; with a token, a
  Host that is neither a known name nor an IP address needs the token on
  that very request (header, query or cookie), reads and page included.

``AccessPolicy.refusal`` takes an ASGI-style scope, so the e-stop listener
(``app.web.estop_listener``) and the viser gate apply the very same decision.

Errors are JSON shaped like FastAPI's validation errors, naming the header,
query parameter or cookie at fault.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import math
import secrets
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from typing import Any, NamedTuple
from urllib.parse import parse_qs, urlsplit

from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger(__name__)

#: shortest token accepted [characters]
MIN_TOKEN_CHARS = 16
#: fewest distinct characters a token must use
MIN_TOKEN_DISTINCT = 8
#: least entropy a token must show: its length times the Shannon entropy of its
#: character frequencies [bit] (``secrets.token_urlsafe(12)`` scores >= 49)
MIN_TOKEN_BITS = 48.0
#: the cookie a browser session carries the token in
COOKIE_NAME = "peekpass_token"
#: the query parameter WebSockets (and the sign-in page) carry the token in
QUERY_NAME = "token"
#: header names accepted for the token on REST calls (lower case)
TOKEN_HEADER = "x-peekpass-token"
#: HTTP methods that never change state
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: Host names a loopback server answers to without a token (``testserver`` is
#: Starlette's TestClient; it does not resolve in DNS, so it cannot be rebound)
DEFAULT_ALLOWED_HOSTS = ("localhost", "127.0.0.1", "::1", "testserver")
#: WebSocket close code for a policy violation (RFC 6455)
WS_POLICY_VIOLATION = 1008


class InsecureBindError(Exception):
    """The server was asked to listen where it cannot protect itself."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) only accepts local connections."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def token_bits(token: str) -> float:
    """Entropy estimate of ``token``: length x Shannon entropy of its character frequencies [bit].

    An upper bound on what a guesser faces (it knows nothing of words or
    keyboard runs), so it only refuses tokens that are plainly not random.
    """
    n = len(token)
    if n == 0:
        return 0.0
    return -n * sum(c / n * math.log2(c / n) for c in Counter(token).values())


def token_weakness(token: str) -> str | None:
    """Why ``token`` is too weak to guard the robot, or None when it is acceptable.

    Rule: at least ``MIN_TOKEN_CHARS`` characters, all printable ASCII without
    spaces (tokens travel in headers, which strip whitespace), at least
    ``MIN_TOKEN_DISTINCT`` distinct characters and ``token_bits`` >= ``MIN_TOKEN_BITS``.
    """
    if len(token) < MIN_TOKEN_CHARS:
        return f"it is {len(token)} characters, shorter than the {MIN_TOKEN_CHARS} required"
    if not all("!" <= ch <= "~" for ch in token):
        return "it contains spaces, control or non-ASCII characters"
    distinct = len(set(token))
    if distinct < MIN_TOKEN_DISTINCT:
        return f"it uses only {distinct} distinct characters (at least {MIN_TOKEN_DISTINCT} required)"
    bits = token_bits(token)
    if bits < MIN_TOKEN_BITS:
        return (f"its characters carry about {bits:.0f} bits of entropy "
                f"(at least {MIN_TOKEN_BITS:.0f} required)")
    return None


def check_token(token: str) -> None:
    """Refuse a weak token (see ``token_weakness``).

    Raises:
        InsecureBindError: naming the rule the token breaks and how to make a good one.
    """
    why = token_weakness(token)
    if why is not None:
        raise InsecureBindError(
            f"PEEKPASS_TOKEN is too weak: {why}. Make one with "
            "`python -c 'import secrets; print(secrets.token_urlsafe(24))'`."
        )


def check_bind(
    host: str,
    token: str | None,
    *,
    viser_host: str | None = None,
) -> None:
    """Refuse a bind that would expose the robot without access control.

    Args:
        host: the API server's bind address.
        token: the configured access token (None: no token).
        viser_host: the viser 3D view's bind address (None: viser is off).

    Raises:
        InsecureBindError: with a message saying why and what to do (also for a
            weak token on any bind, see ``check_token``).
    """
    if not is_loopback(host):
        if not token:
            raise InsecureBindError(
                f"refusing to listen on {host}: that address is reachable from other machines "
                "and no access token is set. Set PEEKPASS_TOKEN (at least "
                f"{MIN_TOKEN_CHARS} random characters, e.g. `python -c 'import secrets; "
                "print(secrets.token_urlsafe(24))'`) or bind 127.0.0.1."
            )
    if token:
        check_token(token)
    if viser_host is not None and not is_loopback(viser_host):
        raise InsecureBindError(
            f"refusing to bind the viser 3D view on {viser_host}: viser has no access control "
            "of its own, so it only binds loopback. Reach it remotely through an SSH tunnel "
            "(ssh -L 8080:127.0.0.1:8080 robot) or switch it off (PEEKPASS_VISER=false)."
        )


def docs_enabled(host: str, requested: bool | None) -> bool:
    """Whether ``/docs`` and the OpenAPI schema are served: on loopback, or when asked for."""
    return is_loopback(host) if requested is None else requested


def is_ip_literal(host: str) -> bool:
    """Whether ``host`` is an IP address (which DNS rebinding cannot produce)."""
    try:
        ipaddress.ip_address(host.strip().strip("[]"))
    except ValueError:
        return False
    return True


def token_matches(given: str | None, expected: str) -> bool:
    """Constant-time comparison of a presented token with the configured one."""
    if given is None:
        return False
    return secrets.compare_digest(given.encode("utf-8"), expected.encode("utf-8"))


class Refusal(NamedTuple):
    """Why a request is refused: HTTP status, error location, message and type."""

    status: int
    loc: list[str]
    message: str
    kind: str


@dataclass(frozen=True)
class AccessPolicy:
    """What the middleware (and the e-stop listener and viser gate) enforce.

    Attributes:
        token: the access token; None leaves the server open to loopback clients only.
        allowed_origins: extra ``scheme://host[:port]`` origins besides the server's own.
        allowed_hosts: Host header names always accepted (with a token, any IP
            address is accepted as well; other names need the token).
    """

    token: str | None = None
    allowed_origins: frozenset[str] = field(default_factory=frozenset)
    allowed_hosts: frozenset[str] = field(default_factory=lambda: frozenset(DEFAULT_ALLOWED_HOSTS))

    @classmethod
    def build(
        cls,
        token: str | None,
        allowed_origins: Iterable[str] = (),
        allowed_hosts: Iterable[str] = DEFAULT_ALLOWED_HOSTS,
    ) -> AccessPolicy:
        """A policy from settings values.

        Raises:
            InsecureBindError: the token is too weak (see ``check_token``).
        """
        if token:
            check_token(token)
        return cls(
            token=token or None,
            allowed_origins=frozenset(o.rstrip("/").lower() for o in allowed_origins),
            allowed_hosts=frozenset(h.strip("[]").lower() for h in allowed_hosts),
        )

    def refusal(self, scope: Scope) -> Refusal | None:
        """Why the request or WebSocket of ``scope`` (ASGI ``http``/``websocket``) is refused, or None."""
        headers = _headers(scope)
        websocket = scope["type"] == "websocket"
        method = "GET" if websocket else str(scope.get("method", "GET")).upper()
        host = _host_name(headers.get("host", ""))
        if self.token is None:
            if host not in self.allowed_hosts and not is_loopback(host):
                return Refusal(421, ["header", "host"],
                               f"host {host!r} is not served: without a token this server answers "
                               "only to its loopback name", "host_not_allowed")
        elif host not in self.allowed_hosts and not is_ip_literal(host) \
                and not token_matches(self._any_token(scope, headers), self.token):
            # A name this server does not know may be a DNS-rebinding page, which
            # never holds the token: it gets nothing, not even loopback reads.
            return Refusal(421, ["header", "host"],
                           f"host {host!r} is not a name of this server: send the access token "
                           "with the request", "host_not_allowed")
        origin = headers.get("origin")
        same_origin = origin is None or self._origin_allowed(origin, headers)
        if not same_origin and (websocket or method not in SAFE_METHODS):
            return Refusal(403, ["header", "origin"],
                           f"origin {origin!r} may not use this server", "origin_not_allowed")
        if self.token is None:
            return None
        path = str(scope.get("path", ""))
        if not websocket and method in SAFE_METHODS:
            if not path.startswith("/api") or _client_is_loopback(scope):
                return None
        if websocket:
            presented = _query(scope, QUERY_NAME) or _cookie(headers, COOKIE_NAME) \
                or _header_token(headers)
            loc = ["query", QUERY_NAME]
        else:
            presented = _header_token(headers)
            # The session cookie counts for reads, and for changes only with a (same-)origin
            # header: browsers send Origin on every cross-origin or state-changing fetch.
            if presented is None and (method in SAFE_METHODS or origin is not None):
                presented = _cookie(headers, COOKIE_NAME)
            loc = ["header", "authorization"]
        if token_matches(presented, self.token):
            return None
        message = "missing access token" if presented is None else "wrong access token"
        return Refusal(401, loc, message, "unauthorized")

    def signs_in(self, scope: Scope) -> bool:
        """A ``GET /?token=...`` with the right token: answer it with the session cookie."""
        if self.token is None or scope.get("path") != "/" or scope.get("method") != "GET":
            return False
        return token_matches(_query(scope, QUERY_NAME), self.token)

    def session_cookie(self) -> str:
        """The ``Set-Cookie`` value that signs a browser in (HttpOnly, SameSite=Strict)."""
        return f"{COOKIE_NAME}={self.token or ''}; Path=/; HttpOnly; SameSite=Strict"

    def _origin_allowed(self, origin: str, headers: dict[str, str]) -> bool:
        origin = origin.strip().rstrip("/").lower()
        if origin in self.allowed_origins:
            return True
        parts = urlsplit(origin)
        host = headers.get("host", "").strip().lower()
        return bool(parts.netloc) and parts.netloc == host and parts.scheme in ("http", "https")

    @staticmethod
    def _any_token(scope: Scope, headers: dict[str, str]) -> str | None:
        return _header_token(headers) or _query(scope, QUERY_NAME) or _cookie(headers, COOKIE_NAME)


def _headers(scope: Scope) -> dict[str, str]:
    """Request headers, lower-case names; a repeated header keeps its first value."""
    out: dict[str, str] = {}
    for raw_name, raw_value in scope.get("headers", []):
        name = raw_name.decode("latin-1").lower()
        out.setdefault(name, raw_value.decode("latin-1"))
    return out


def _host_name(host_header: str) -> str:
    """``example.org:8000`` -> ``example.org``; ``[::1]:8000`` -> ``::1``."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1:].partition("]")[0]
    if host.count(":") == 1:
        return host.partition(":")[0]
    return host


def _cookie(headers: dict[str, str], name: str) -> str | None:
    raw = headers.get("cookie")
    if not raw:
        return None
    jar: SimpleCookie = SimpleCookie()
    try:
        jar.load(raw)
    except Exception:  # noqa: BLE001 - a malformed cookie header is just "no cookie"
        return None
    morsel = jar.get(name)
    return None if morsel is None else morsel.value


def _query(scope: Scope, name: str) -> str | None:
    raw = scope.get("query_string", b"").decode("latin-1")
    values = parse_qs(raw).get(name)
    return values[0] if values else None


def _header_token(headers: dict[str, str]) -> str | None:
    auth = headers.get("authorization", "")
    scheme, _, value = auth.partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    token = headers.get(TOKEN_HEADER)
    return token.strip() if token else None


def _client_is_loopback(scope: Scope) -> bool:
    client = scope.get("client")
    if not client:
        return False
    return is_loopback(str(client[0]))


def error_body(loc: list[str], message: str, kind: str) -> bytes:
    """A JSON error body shaped like FastAPI's validation errors."""
    return json.dumps({"detail": [{"loc": loc, "msg": message, "type": kind}]}).encode()


class AccessControl:
    """ASGI middleware that applies an ``AccessPolicy`` to HTTP requests and WebSockets.

    Args:
        app: the wrapped ASGI app.
        policy: what to enforce.
    """

    def __init__(self, app: ASGIApp, policy: AccessPolicy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self.policy.refusal(scope)
        if refusal is not None:
            log.warning("refused %s %s: %s", scope["type"], scope.get("path"), refusal.message)
            if scope["type"] == "websocket":
                await self._close_websocket(receive, send, refusal.message)
            else:
                await self._http_error(send, refusal)
            return
        if scope["type"] == "http" and self.policy.signs_in(scope):
            await self.app(scope, receive, self._with_cookie(send))
            return
        await self.app(scope, receive, send)

    # -- answers ------------------------------------------------------------------
    def _with_cookie(self, send: Send) -> Send:
        cookie = self.policy.session_cookie()

        async def send_with_cookie(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers: list[Any] = list(message.get("headers", []))
                headers.append((b"set-cookie", cookie.encode("latin-1")))
                message = {**message, "headers": headers}
            await send(message)

        return send_with_cookie

    @staticmethod
    async def _http_error(send: Send, refusal: Refusal) -> None:
        body = error_body(refusal.loc, refusal.message, refusal.kind)
        headers = [(b"content-type", b"application/json"),
                   (b"content-length", str(len(body)).encode())]
        if refusal.status == 401:
            headers.append((b"www-authenticate", b'Bearer realm="peekpass"'))
        await send({"type": "http.response.start", "status": refusal.status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    @staticmethod
    async def _close_websocket(receive: Receive, send: Send, message: str) -> None:
        first = await receive()
        if first.get("type") == "websocket.connect":
            await send({"type": "websocket.close", "code": WS_POLICY_VIOLATION,
                        "reason": message[:120]})
