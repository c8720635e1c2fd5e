"""An app served by uvicorn in a thread on a free 127.0.0.1 port, for the browser and live-server tests."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from typing import Any

import uvicorn

from app.runtime.loop import Runtime
from app.web.main import create_app
from tests.app.conftest import wait_for


def free_port() -> int:
    """A 127.0.0.1 TCP port nothing listened on a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve_app(app: Any) -> Iterator[str]:
    """Serve ``app`` until the generator is closed; yields its base URL."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           ws="websockets-sansio"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        wait_for(lambda: server.started, timeout_s=10.0)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=15.0)


def serve_runtime(runtime: Runtime) -> Iterator[tuple[str, Runtime]]:
    """Serve the dashboard over ``runtime`` (``serve_app``); yields its base URL and the runtime."""
    for url in serve_app(create_app(runtime.settings, runtime=runtime)):
        yield url, runtime
