"""A REST flood from loopback cannot starve the control loop (issue 29 item 5).

40 clients looping ``GET /api/runs?limit=500`` over 830 stored runs took the
loop of a real ``peekpass serve`` to 3.4 ticks/s. Here the same server setup
(simulator, the peek planner in its own process, 10 Hz, run history on) is
flooded from a separate process for ``FLOOD_S`` seconds while the test counts
the loop's ticks and e-stops through ``POST /api/estop``. The bounds are the
issue's own: at least 9.5 ticks/s in every 5 s window, no deadline fault,
e-stop p99 at most 0.25 s. (Here, at a load average of ~10 from other work, the flooded loop
kept 9.8-10.2 ticks/s per window with the e-stop p99 at 0.09 s; before the fix 3.8 ticks/s,
18 deadline misses, e-stops of 4.4 s.)

The machine is shared: when other processes keep the loop from 9.5 ticks/s before any flood
(measured first, for ``WINDOW_S`` seconds and more), the test is skipped rather than blamed on
the web side.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
from pathlib import Path

import pytest

from app.runtime.loop import Runtime
from app.runtime.store import RunStore, to_json
from app.settings import Settings
from app.web.main import create_app
from app.web.server import GIL_SWITCH_INTERVAL_S
from bench.child import ThreadedServer
from planner.config import PlannerParams
from tests.app.attacks import start_rest_flood
from tests.app.conftest import wait_for

#: Their bounds are wall-clock times: `make test` runs this file alone, after the parallel tests.
pytestmark = pytest.mark.serial

RUNS = 830
CLIENTS = 40
FLOOD_S = 16.0
WINDOW_S = 5.0
#: what the flood asks for (``FLOOD_PATH=/api/health`` tries the cheapest route instead)
FLOOD_PATH = os.environ.get("FLOOD_PATH", "/api/runs?limit=500")


def store_runs(data_dir: Path, n: int) -> None:
    """``n`` finished runs with the planner's full parameter set and a page of metrics."""
    store = RunStore(data_dir)
    params = to_json(PlannerParams().model_dump())
    metrics = to_json({f"metric_{i}": float(i) for i in range(30)})
    for i in range(n):
        run_id = f"run-{i:05d}"
        store.submit("insert", {
            "id": run_id, "mission_id": f"m{i}", "demo": 1, "status": "running", "goal_x_m": 40.0,
            "goal_y_m": 0.0, "tolerance_m": 0.5, "scenario": "overtake", "planner": "peek",
            "params": params, "metrics": "{}", "outcome": "", "created_s": 1e9 + i,
            "started_s": 1e9 + i, "finished_s": None, "owner": store.owner})
        store.submit("finish", {"id": run_id, "status": "succeeded", "metrics": metrics,
                                "outcome": "reached the goal", "finished_s": 1e9 + i + 30})
        if i % 200 == 0:
            store.flush()
    store.close()


def windows_of(ticks: list[float], start: float, end: float) -> list[float]:
    """Ticks per second in every ``WINDOW_S`` window of [start, end), sliding by 1 s."""
    windows, t = [], start
    while t + WINDOW_S <= end:
        windows.append(sum(1 for x in ticks if t <= x < t + WINDOW_S) / WINDOW_S)
        t += 1.0
    return windows


def estop_seconds(port: int) -> float:
    start = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=10.0) as sock:
        sock.sendall(b"POST /api/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n"
                     b"Connection: close\r\n\r\n")
        answer = sock.recv(65536)
    assert answer.startswith(b"HTTP/1.1 200"), answer[:80]
    return time.monotonic() - start


@pytest.mark.timeout(180)
def test_a_rest_flood_cannot_starve_the_control_loop(tmp_path: Path) -> None:
    store_runs(tmp_path, RUNS)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # as `peekpass serve` runs
    settings = Settings(data_dir=tmp_path, port=0, estop_port=0, viser=False, record=False, demo=True)
    runtime = Runtime(settings)
    ticks: list[float] = []
    runtime.subscribe(lambda _snap: ticks.append(time.monotonic()))
    app = create_app(settings, runtime=runtime)
    try:
        with ThreadedServer(app) as server:
            wait_for(lambda: len(ticks) >= 20, timeout_s=60.0)  # past the planner's warm-up
            assert app.state.store.count_runs() >= RUNS
            quiet_start = time.monotonic()
            cpu0 = time.process_time()
            time.sleep(WINDOW_S + 2.0)
            quiet_cpu = (time.process_time() - cpu0) / (time.monotonic() - quiet_start)
            quiet = windows_of(ticks, quiet_start, time.monotonic())
            if min(quiet) < 9.5:
                pytest.skip(f"the machine is too busy: {min(quiet)} ticks/s before any flood")
            misses_before = runtime.deadlines.misses
            flood = start_rest_flood(server.port, FLOOD_S, CLIENTS, FLOOD_PATH)
            time.sleep(1.0)  # the flood is on
            start = time.monotonic()
            cpu0 = time.process_time()
            estops: list[float] = []
            faults: set[str] = set()
            stop = threading.Event()

            def watch_faults() -> None:
                while not stop.is_set():
                    faults.update(f for f in runtime.snapshot.faults if "deadline" in f)
                    time.sleep(0.05)

            watcher = threading.Thread(target=watch_faults)
            watcher.start()
            while time.monotonic() < start + FLOOD_S - 2.0:
                estops.append(estop_seconds(server.port))
                runtime.reset_estop()
                time.sleep(0.4)
            end = time.monotonic()
            flood_cpu = (time.process_time() - cpu0) / (end - start)
            stop.set()
            watcher.join()
            out, _ = flood.communicate(timeout=60.0)
    finally:
        sys.setswitchinterval(interval)
    answered = {int(k): v for k, v in json.loads(out).items()}
    windows = windows_of(ticks, start, end)
    estops.sort()
    p99 = estops[min(len(estops) - 1, int(0.99 * len(estops)))]
    report = (f"quiet {quiet}, ticks/s per window {[round(w, 2) for w in windows]}, e-stop p99 {p99:.3f} s "
              f"max {estops[-1]:.3f} s over {len(estops)}, answers {answered}, "
              f"deadline misses {runtime.deadlines.misses - misses_before}")
    gaps = [(round(b - start, 2), round(b - a, 3)) for a, b in zip(ticks, ticks[1:], strict=False)
            if b - a > 0.15 and start < b < end]
    report += (f", server process {quiet_cpu:.2f} cores quiet, {flood_cpu:.2f} flooded; "
               f"tick gaps over 0.15 s (s into the flood, gap) {gaps}")
    print(report)
    assert sum(answered.values()) > CLIENTS  # the flood was served (or refused), not idle
    assert app.state.run_pages.built < sum(answered.values()) / 10  # pages reused, not rebuilt
    assert windows and min(windows) >= 9.5, report
    assert not faults, report
    assert p99 <= 0.25, report
