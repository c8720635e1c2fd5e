"""Attacks the security tests run against a live server, in a process of their own.

``python -m tests.app.attacks connect-flood PORT SECONDS`` opens connections to
127.0.0.1:PORT as fast as it can for SECONDS, keeping the newest
``KEEP_OPEN`` open (the older ones are closed), and prints how many it opened.
``python -m tests.app.attacks rest-flood PORT SECONDS CLIENTS PATH`` runs
CLIENTS keep-alive clients, each sending ``GET PATH`` in a loop for SECONDS,
and prints the answers by status. ``python -m tests.app.attacks slowloris PORT
SECONDS N`` opens N connections that never finish their request head (see
``SlowlorisChild``). Separate processes, so an attacker does not share the
server's GIL, as no real attacker does.
"""

from __future__ import annotations

import errno
import queue
import selectors
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

#: connections the flood keeps open at once
KEEP_OPEN = 50
#: the most connections one flood opens, whatever the time (a bound)
MAX_CONNECTIONS = 200_000
#: the start of a request that never finishes (no blank line)
PARTIAL_HEAD = b"POST /api/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: appl"
#: the slowloris child reports its count after every this many connections
REPORT_EVERY = 50
ROOT = Path(__file__).resolve().parents[2]


def slowloris(port: int, n: int, opened: Callable[[int], None] = lambda k: None) -> list[socket.socket]:
    """Open ``n`` connections to ``port``, each sending ``PARTIAL_HEAD`` and then nothing."""
    socks = []
    for _ in range(n):
        sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        try:
            sock.sendall(PARTIAL_HEAD)
        except OSError:
            pass  # refused at once: counted as closed by the server
        socks.append(sock)
        if len(socks) % REPORT_EVERY == 0:
            opened(len(socks))
    return socks


def server_closed(sock: socket.socket) -> bool:
    """Whether the server has ended this connection (EOF, reset, or a 503/413 then EOF)."""
    sock.setblocking(False)
    try:
        data = sock.recv(65536)
    except BlockingIOError:
        return False
    except OSError:
        return True
    finally:
        sock.setblocking(True)
    if not data:
        return True
    assert data.startswith(b"HTTP/1.1 "), data[:40]
    return server_closed(sock) or b"Connection: close" in data


def slowloris_child(port: int, n: int, seconds: float) -> None:
    """The slowloris child's side: ``open K`` lines while opening, ``opened N`` when done; then
    each ``check`` line on stdin is answered by ``held H`` (connections the server still holds
    open); stdin's end, or ``seconds`` after the start, closes them all."""
    end = time.monotonic() + seconds
    socks = slowloris(port, n, lambda k: print(f"open {k}", flush=True))
    print(f"opened {len(socks)}", flush=True)
    selector = selectors.DefaultSelector()
    selector.register(sys.stdin, selectors.EVENT_READ)
    while (left := end - time.monotonic()) > 0 and selector.select(left):
        line = sys.stdin.readline()
        if not line:
            break
        print(f"held {sum(not server_closed(s) for s in socks)}", flush=True)
    for sock in socks:
        sock.close()


class SlowlorisChild:
    """``slowloris_child`` in a process of its own, read as it goes (``opened``, ``held``).

    Args:
        port: the server's port.
        n: connections to open.
        seconds: the child's lifetime at most [s].
    """

    def __init__(self, port: int, n: int, seconds: float) -> None:
        self.n = n
        #: connections opened so far (the child's last report)
        self.opened = 0
        self.done = threading.Event()
        self._held: queue.Queue[int] = queue.Queue()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tests.app.attacks", "slowloris", str(port), str(seconds), str(n)],
            cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            word, count = line.split()
            if word in ("open", "opened"):
                self.opened = int(count)
                if word == "opened":
                    self.done.set()
            elif word == "held":
                self._held.put(int(count))
        self.done.set()

    def held(self, timeout_s: float = 30.0) -> int:
        """How many of its connections the server still holds open, now."""
        assert self.process.stdin is not None
        self.process.stdin.write("check\n")
        self.process.stdin.flush()
        return self._held.get(timeout=timeout_s)

    def close(self) -> None:
        """Close its connections and wait for it."""
        if self.process.stdin is not None:
            self.process.stdin.close()
        try:
            self.process.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._reader.join(timeout=5.0)

    def __enter__(self) -> SlowlorisChild:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
    elif kind == "slowloris":
        (n,) = rest
        slowloris_child(int(port), int(n), float(seconds))
    elif kind == "rest-flood":
        clients, path = rest
        print(json.dumps(rest_flood(int(port), float(seconds), int(clients), path)), flush=True)
    else:
        raise SystemExit(f"unknown attack {kind!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
