"""Attacks the security tests run against a live server, in a process of their own.

``python -m tests.app.attacks connect-flood PORT SECONDS`` opens connections to
127.0.0.1:PORT as fast as it can for SECONDS, keeping the newest
``KEEP_OPEN`` open (the older ones are closed), and prints how many it opened.
``python -m tests.app.attacks rest-flood PORT SECONDS CLIENTS PATH`` runs
CLIENTS keep-alive clients, each sending ``GET PATH`` in a loop for SECONDS,
and prints the answers by status. Separate processes, so a flood does not
share the server's GIL.
"""

from __future__ import annotations

import errno
import socket
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

#: connections the flood keeps open at once
KEEP_OPEN = 50
#: the most connections one flood opens, whatever the time (a bound)
MAX_CONNECTIONS = 200_000
ROOT = Path(__file__).resolve().parents[2]


def connect_flood(port: int, seconds: float) -> int:
    """Open connections to ``port`` for ``seconds``, the newest ``KEEP_OPEN`` kept; returns the count."""
    opened: deque[socket.socket] = deque()
    count = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end and count < MAX_CONNECTIONS:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)  # no waiting for the handshake: the next one at once
        if sock.connect_ex(("127.0.0.1", port)) not in (0, errno.EINPROGRESS):
            sock.close()
            continue
        count += 1
        opened.append(sock)
        while len(opened) > KEEP_OPEN:
            opened.popleft().close()
    for sock in opened:
        sock.close()
    return count


def rest_flood(port: int, seconds: float, clients: int, path: str) -> dict[int, int]:
    """``clients`` threads looping ``GET path`` on keep-alive connections; answers by status."""
    import http.client
    import threading

    statuses: dict[int, int] = {}
    lock = threading.Lock()
    end = time.monotonic() + seconds

    def client() -> None:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10.0)
        while time.monotonic() < end:
            try:
                conn.request("GET", path)
                response = conn.getresponse()
                response.read()
                status = response.status
            except (OSError, http.client.HTTPException):
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10.0)
                status = 0
            with lock:
                statuses[status] = statuses.get(status, 0) + 1
        conn.close()

    threads = [threading.Thread(target=client) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return statuses


def start_rest_flood(port: int, seconds: float, clients: int, path: str) -> subprocess.Popen[str]:
    """``rest_flood`` in a child process (its answers by status, as JSON, on stdout when it ends)."""
    return subprocess.Popen([sys.executable, "-m", "tests.app.attacks", "rest-flood", str(port),
                             str(seconds), str(clients), path], cwd=ROOT, stdout=subprocess.PIPE,
                            text=True)


def start_connect_flood(port: int, seconds: float) -> subprocess.Popen[str]:
    """``connect_flood`` in a child process (read its count from stdout when it ends)."""
    return subprocess.Popen([sys.executable, "-m", "tests.app.attacks", "connect-flood", str(port),
                             str(seconds)], cwd=ROOT, stdout=subprocess.PIPE, text=True)


def main(argv: list[str]) -> int:
    import json

    kind, port, seconds, *rest = argv
    if kind == "connect-flood":
        print(connect_flood(int(port), float(seconds)), flush=True)
    elif kind == "rest-flood":
        clients, path = rest
        print(json.dumps(rest_flood(int(port), float(seconds), int(clients), path)), flush=True)
    else:
        raise SystemExit(f"unknown attack {kind!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
