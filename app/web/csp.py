"""The Content-Security-Policy (and its companion headers) on every answer of the app.

The dashboard, history, replay and tuning pages draw recorded and live data
(run metadata, metric names, parameter descriptions) into the page. The
pages' scripts insert such data as text, never as markup; this policy is the
second line: even a string that got into the DOM as markup cannot run script,
because only script files from the app's own origin run (no inline script, no
``eval``, no event-handler attributes). Styles allow inline ``style``
attributes, which the pages (and Swagger UI) set for bar widths and colours.
The API docs pages (``app.web.api_docs``) start from local script files, so they
work under the same policy.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["CONTENT_SECURITY_POLICY", "SECURITY_HEADERS", "ContentSecurityPolicy"]

#: what the app's pages may load and run (``connect-src 'self'`` covers the same-origin WebSockets)
CONTENT_SECURITY_POLICY = "; ".join([
    "default-src 'self'",
    "script-src 'self'",
    "style-src 'self' 'unsafe-inline'",
    "img-src 'self' data: blob:",
    "font-src 'self' data:",
    "connect-src 'self'",
    "worker-src 'self' blob:",
    "object-src 'none'",
    "base-uri 'none'",
    "form-action 'self'",
    "frame-ancestors 'self'",  # the history page's compare view frames replays
])
#: headers added to every HTTP answer (lower-case names)
SECURITY_HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"content-security-policy", CONTENT_SECURITY_POLICY.encode("latin-1")),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"same-origin"),
)


class ContentSecurityPolicy:
    """ASGI middleware that adds ``SECURITY_HEADERS`` to every HTTP response.

    Args:
        app: the wrapped ASGI app.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {name.lower() for name, _ in message.get("headers", [])}
                extra = [h for h in SECURITY_HEADERS if h[0] not in names]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)
