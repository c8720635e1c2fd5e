"""An app served by uvicorn in a thread on a free 127.0.0.1 port, for browser tests."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import uvicorn

from tests.app.conftest import wait_for
from tests.app.web.test_browser import free_port


def serve_app(app: Any) -> Iterator[str]:
    """Serve ``app`` until the generator is closed; yields its base URL."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           ws="websockets-sansio"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    wait_for(lambda: server.started, timeout_s=10.0)
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=10.0)
