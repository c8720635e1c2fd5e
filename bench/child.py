"""A server to measure: ``peekpass serve`` in a child process, or the app in a thread (tests).

Shared by the benchmarks that measure the whole server (``bench.load``,
``bench.load_recording``, ``bench.busy``, ``bench.tuning``) and by the tests
that serve an app over real sockets. Loopback only: everything binds
``HOST``; a child is stopped (SIGINT, then killed) when its block ends.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx

from app.web.http_guard import uvicorn_config

HOST = "127.0.0.1"
#: seconds a fresh server runs before a benchmark starts measuring it
WARMUP_S = 5.0


def free_port() -> int:
    """A port that was free on 127.0.0.1 a moment ago."""
    with socket.socket() as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


def rss_mib(pid: int) -> float:
    """Resident memory of a process [MiB] (Linux ``/proc``; NaN elsewhere)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


@contextlib.contextmanager
def serve_child(port: int, data_dir: Path, extra_env: dict[str, str] | None = None,
                start_timeout_s: float = 60.0) -> Iterator[subprocess.Popen[bytes]]:
    """``peekpass serve`` on 127.0.0.1:``port`` in a child process, stopped on exit."""
    env = {**os.environ, "PEEKPASS_VISER": "false", "PEEKPASS_DATA_DIR": str(data_dir),
           "PEEKPASS_HOST": HOST, **(extra_env or {})}
    env.pop("PEEKPASS_TOKEN", None)
    cmd = [sys.executable, "-m", "app.cli", "serve", "--host", HOST, "--port", str(port)]
    child = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + start_timeout_s
        while True:
            if child.poll() is not None:
                err = child.stderr.read().decode(errors="replace") if child.stderr else ""
                raise RuntimeError(f"server exited with {child.returncode}: {err[-2000:]}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"http://{HOST}:{port}/api/health", timeout=1.0).status_code == 200:
                    break
            if time.monotonic() > deadline:
                raise RuntimeError(f"server did not answer within {start_timeout_s:g} s")
            time.sleep(0.2)
        yield child
    finally:
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
            try:
                child.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()


class ThreadedServer:
    """The app served by uvicorn in a thread on 127.0.0.1 (tests); a context manager.

    Args:
        app: the app of ``app.web.main.create_app`` (its ``state.settings`` give the limits).
        port: port to bind (0: a free one, see ``port`` after start).
    """

    def __init__(self, app: Any, port: int = 0) -> None:
        import uvicorn

        self.port = port or free_port()
        # the limits ``peekpass serve`` runs with (app.web.http_guard), from the app's own settings
        config = uvicorn_config(app, app.state.settings, host=HOST, port=self.port)
        self.server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self.server.run, name="uvicorn", daemon=True)

    @property
    def base_url(self) -> str:
        return f"http://{HOST}:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://{HOST}:{self.port}/ws/stream"

    def __enter__(self) -> ThreadedServer:
        self._thread.start()
        deadline = time.monotonic() + 20.0
        while not self.server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError("test server did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self._thread.join(timeout=10.0)
