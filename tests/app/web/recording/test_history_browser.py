"""The run history page: lists the stored runs, filters them, opens a replay, compares two.

Debian's Chromium through Playwright (tests/app/web/chromium.py); skipped without it.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.runtime.loop import Runtime
from app.web.main import create_app
from recording.mission import MissionStatus
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_app
from tests.app.web.chromium import BROWSER, open_page

pytestmark = BROWSER


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Runtime]]:
    data_dir: Path = tmp_path_factory.mktemp("history")
    runtime = Runtime(fast_settings(data_dir=data_dir, demo=False, tick_hz=50.0, record=True), backend=HallwayBackend(),
                      planner=GoalPlanner(speed_mps=2.0))
    app = create_app(runtime.settings, runtime=runtime)
    for url in serve_app(app):
        _record_two_runs(app, runtime, url)
        yield url, runtime


def _record_two_runs(app: Any, runtime: Runtime, url: str) -> None:
    """Two runs on the served app, both closed: one succeeded, one cancelled mid-way."""
    with httpx.Client(base_url=url, timeout=10.0) as client:
        done = client.post("/api/missions", json={"goal": {"x": 4.0, "y": 0.0}}).json()["id"]
        wait_for(lambda: runtime.missions.get(done).status is MissionStatus.SUCCEEDED, timeout_s=10.0)
        far = client.post("/api/missions", json={"goal": {"x": 19.0, "y": 0.0}}).json()["id"]
        recordings = app.state.recordings
        wait_for(lambda: recordings.recorder.current is not None and far in recordings.recorder.current.key
                 and recordings.recorder.ticks_written > 5, timeout_s=10.0)
        client.delete(f"/api/missions/{far}")
        wait_for(lambda: recordings.recorder.current is None, timeout_s=10.0)
        app.state.store.flush()

        def both_closed() -> bool:  # the recorder process closes each file after its mission ends
            runs = client.get("/api/runs").json()["runs"]
            return len(runs) == 2 and all((r.get("recording") or {}).get("complete") for r in runs)

        wait_for(both_closed, timeout_s=30.0, step_s=0.1)


def test_history_lists_filters_replays_and_compares(browser: Any, served: tuple[str, Runtime]) -> None:
    url, _ = served
    page, errors = open_page(browser, url + "/static/history.html", "body[data-ready='1']")
    assert page.get_attribute("body", "data-rows") == "2"
    page.select_option("#filter-status", "cancelled")
    assert page.get_attribute("body", "data-rows") == "1"
    assert page.text_content("#runs tbody tr td:nth-child(6)") == "cancelled"
    page.select_option("#filter-status", "")
    assert page.get_attribute("body", "data-rows") == "2"
    page.locator("#runs .pick").nth(0).click()  # each tick re-renders the table
    page.locator("#runs .pick").nth(1).click()
    page.wait_for_selector("#compare:not([disabled])")
    page.click("#compare")
    page.wait_for_selector("#comparison:not([hidden])")
    header = page.text_content("#compare-table thead")
    ids = [tr.get_attribute("data-run") for tr in page.query_selector_all("#runs tbody tr")]
    assert all(run_id in header for run_id in ids)
    assert len(page.query_selector_all("#compare-replays iframe")) == 2
    for frame in page.frames[1:]:
        frame.wait_for_selector("body[data-ready='1']", timeout=10_000)
        assert int(frame.get_attribute("body", "data-ticks")) > 0
    page.click("#runs tbody tr:nth-child(1) a.replay")
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    assert "replay.html?rec=" in page.url and int(page.get_attribute("body", "data-ticks")) > 0
    page.close()
    assert errors == []


#: where each card of a page is, and how wide the page is and scrolls
CARD_BOXES = """() => ({ width: window.innerWidth, scroll: document.documentElement.scrollWidth,
  cards: [...document.querySelectorAll('.card, .map-panel')].map((c) => {
    const r = c.getBoundingClientRect(); return [r.left, r.right, c.scrollWidth, c.clientWidth]; }) })"""


@pytest.mark.parametrize("width", [1280, 1920])
def test_the_compare_view_shows_both_replays_whole(browser: Any, served: tuple[str, Runtime], width: int) -> None:
    url, _ = served
    page = browser.new_page(viewport={"width": width, "height": 900}, bypass_csp=True)
    page.goto(url + "/static/history.html")
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    page.locator("#runs .pick").nth(0).click()
    page.locator("#runs .pick").nth(1).click()
    page.click("#compare")
    frames = page.frames[1:]
    assert len(frames) == 2
    for frame in frames:
        frame.wait_for_selector("body[data-ready='1']", timeout=10_000)
        layout = frame.evaluate(CARD_BOXES)
        assert layout["scroll"] <= layout["width"]  # nothing cut off at the frame's right edge
        assert len(layout["cards"]) == 4  # the map and the three side panels
        for left, right, scroll_w, client_w in layout["cards"]:
            assert 0 <= left and right <= layout["width"] + 0.5 and scroll_w <= client_w + 1
    page.close()


def test_the_replay_pages_of_the_live_server_link_the_history(browser: Any, served: tuple[str, Runtime]) -> None:
    url, _ = served
    page = browser.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
    page.goto(url + "/static/history.html")
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    page.click("#runs tbody tr:nth-child(1) a.replay")
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    assert page.is_visible("#history-link")
    page.click("#history-link")
    page.wait_for_selector("body[data-rows='2']", timeout=10_000)
    page.close()
