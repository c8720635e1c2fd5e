"""Request pacing (``app.web.pacing``): past its budget a client waits its turn; the e-stop never does."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.pacing import HEAVY_WEIGHT, MAX_WAIT_S, RequestPacer
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend


async def _app(scope: Any, receive: Any, send: Any) -> None:  # never called by _turn
    raise AssertionError


def scope(client: str = "127.0.0.1", path: str = "/api/state") -> dict[str, Any]:
    return {"type": "http", "method": "GET", "path": path, "client": (client, 5000)}


def test_turns_follow_the_rate_after_the_burst_and_past_the_wait_are_refused() -> None:
    now = [100.0]
    pacer = RequestPacer(_app, rate_per_s=10.0, burst=3, clock=lambda: now[0])
    waits = [pacer._turn(scope()) for _ in range(4 + int(MAX_WAIT_S * 10) + 3)]
    assert waits[:4] == [0.0] * 4  # the burst (and the one due now)
    assert waits[4:8] == pytest.approx([0.1, 0.2, 0.3, 0.4])  # then one per 1/rate
    booked = [w for w in waits if w <= MAX_WAIT_S]
    assert len(booked) == 4 + int(MAX_WAIT_S * 10)
    assert all(w > MAX_WAIT_S for w in waits[len(booked):])  # refused, and not booked:
    assert waits[-1] == waits[len(booked)]  # a refusal does not push the next turn further
    assert pacer._turn(scope("10.0.0.7")) == 0.0  # another address has its own bucket
    now[0] += 10.0  # an idle client saves up its burst again
    assert [pacer._turn(scope()) for _ in range(4)] == [0.0] * 4
    now[0] += 10.0  # a page of run history counts HEAVY_WEIGHT requests
    assert [pacer._turn(scope(path="/api/runs")) for _ in range(3)] == pytest.approx(
        [0.0, HEAVY_WEIGHT * 0.1 - 0.3, 2 * HEAVY_WEIGHT * 0.1 - 0.3])


def pacer_of(app: Any) -> RequestPacer:
    layer = app.middleware_stack
    while not isinstance(layer, RequestPacer):
        layer = layer.app
    return layer


def test_the_app_paces_requests_but_never_the_estop(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, http_rate_per_s=20.0, http_burst=2),
                      backend=HallwayBackend(), planner=GoalPlanner())
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app) as client:
        pacer = pacer_of(app)
        for _ in range(10):
            assert client.post("/api/estop").status_code == 200
        assert pacer.delayed == 0  # the e-stop is never paced
        for _ in range(10):
            assert client.get("/api/health").status_code == 200
        assert pacer.delayed >= 5  # past the burst of 2 (and what refilled), each waited its turn
        assert pacer.refused == 0
