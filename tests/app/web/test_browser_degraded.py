"""Browser test: the dashboard's badge says when the soft search is shrunk (issue 34, item 3).

Debian's Chromium drives the dashboard through Playwright (skipped without
/usr/bin/chromium; the shared browser of tests/app/web/chromium.py). The
server runs in a thread on a free 127.0.0.1 port, its data in a temporary
folder; its soft search is held at a level by hand, so nothing depends on how
fast this machine is.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from app.runtime.loop import Runtime
from planner.config import PlannerParams
from planner.state import Observation, PlanResult
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_runtime
from tests.app.web.chromium import BROWSER, open_dashboard

pytestmark = BROWSER


class SoftGoalPlanner(GoalPlanner):
    """The fake goal planner with the peek planner's parameters and ``plan_with`` (a soft search to shrink)."""

    def __init__(self) -> None:
        super().__init__(speed_mps=0.3)
        self.params: Any = PlannerParams()
        self.used: list[PlannerParams] = []

    def plan_with(self, obs: Observation, params: PlannerParams) -> PlanResult:
        self.used.append(params)
        return self.plan(obs)


@pytest.fixture(scope="module")
def soft_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Runtime]]:
    data = tmp_path_factory.mktemp("degraded")
    runtime = Runtime(fast_settings(data_dir=data, demo=False, tick_hz=10.0),
                      backend=HallwayBackend(length_m=200.0), planner=SoftGoalPlanner())
    runtime.soft_search.enabled = False  # the level stays where the test puts it
    yield from serve_runtime(runtime)


def test_the_badge_shows_the_level_and_why_and_hides_when_planned_as_set(
        browser: Any, soft_server: tuple[str, Runtime]) -> None:
    url, runtime = soft_server
    page, errors = open_dashboard(browser, url)
    badge = page.locator("#degraded-pill")
    assert badge.is_hidden()
    runtime.soft_search.level = 2
    page.wait_for_selector("#degraded-pill:not([hidden])", timeout=15_000)
    assert badge.inner_text() == "degraded 2" and badge.get_attribute("data-level") == "2"
    title = badge.get_attribute("title") or ""
    assert "psi_samples 256 -> 64" in title and "fail-safe" in title
    runtime.soft_search.level = 0
    page.wait_for_selector("#degraded-pill[hidden]", state="attached", timeout=15_000)
    assert badge.get_attribute("data-level") == "0"
    page.close()
    assert errors == []
