"""Fixtures for the app tests: an app over the fake hallway backend, served by TestClient."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.settings import Settings
from app.web.main import create_app
from tests.app.fakes import GoalPlanner, HallwayBackend


def fast_settings(**overrides: Any) -> Settings:
    # record: no MCAP recorder process per test app (tests/app/web/recording/ switch it on)
    base: dict[str, Any] = {"viser": False, "tick_hz": 20.0, "demo": True, "port": 0,
                            "planner_process": False, "estop_port": 0, "record": False}
    return Settings(**{**base, **overrides})


@pytest.fixture
def runtime() -> Runtime:
    return Runtime(fast_settings(), backend=HallwayBackend(), planner=GoalPlanner())


@pytest.fixture
def client(runtime: Runtime) -> Iterator[TestClient]:
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app) as test_client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield test_client


def wait_for(predicate: Callable[[], bool], timeout_s: float = 3.0, step_s: float = 0.01) -> float:
    """Poll until ``predicate()``; returns the time it took. Fails the test on timeout."""
    start = time.monotonic()
    while not predicate():
        if time.monotonic() - start > timeout_s:
            pytest.fail(f"condition not met within {timeout_s} s")
        time.sleep(step_s)
    return time.monotonic() - start
