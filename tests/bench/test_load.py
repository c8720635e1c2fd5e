"""A short, bounded load run: 20 stream clients plus 50 REST requests/s for a few seconds.

The full 60 s run with the real planner is ``peekpass bench load``; this test
serves the app over real sockets on 127.0.0.1 (uvicorn in a thread, the fake
hallway backend) and checks the loop keeps ticking and every client is served
without an error while the load lasts. It asserts counts, not rates: the rates
(loop ratio, stream Hz, REST percentiles) are what ``peekpass bench load`` reports.
"""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.runtime.loop import Runtime
from app.web.main import create_app
from bench.child import ThreadedServer
from bench.load import LoadReport, measure
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

TICK_HZ = 20.0
DURATION_S = 3.0


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[ThreadedServer, Runtime]]:
    switch = sys.getswitchinterval()
    sys.setswitchinterval(0.001)  # as `peekpass serve` does: the loop and the server share a GIL
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=TICK_HZ), backend=HallwayBackend(),
                      planner=GoalPlanner(speed_mps=0.5))
    try:
        with ThreadedServer(create_app(runtime.settings, runtime=runtime)) as live:
            wait_for(lambda: runtime.snapshot.seq >= 3, timeout_s=10.0)
            yield live, runtime
    finally:
        sys.setswitchinterval(switch)


def test_loop_keeps_ticking_and_everyone_is_served(server: tuple[ThreadedServer, Runtime]) -> None:
    live, runtime = server
    baseline = len(runtime._subscribers)
    seq_before = runtime.snapshot.seq
    report: LoadReport = asyncio.run(
        measure(live.base_url, live.ws_url, DURATION_S, clients=20, rps=50.0,
                nominal_hz=TICK_HZ, server_pid=None, idle_s=0.5, rest_in_child=False)
    )
    assert report.rest_failed == 0 and report.stream_errors == 0, report.errors
    assert report.rest_sent > 0, report
    assert runtime.snapshot.seq > seq_before, "the loop went on ticking under the load"
    assert report.stream_min_frames >= 2, report  # every stream client was served frames
    assert runtime.running and not runtime.snapshot.faults
    wait_for(lambda: len(runtime._subscribers) == baseline, timeout_s=3.0)  # no leaked pumps
