"""The replay page: the maneuver strip's legend, the history link, the playback rate, a run in progress.

Debian's Chromium through Playwright (tests/app/web/chromium.py); skipped without it.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.replay import FILE_ID, create_replay_app
from experiments.episode import run_episode
from recording.episode import EpisodeRecorder
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_app
from tests.app.web.chromium import BROWSER, open_page

pytestmark = BROWSER
#: the strip's legend: replay.js's maneuver colours, the rest, and the two event marks
LEGEND = ["PEEK", "PASS", "FOLLOW", "CRUISE", "MERGE", "STOP", "other", "collision (mark)",
          "personal-space entry (mark)"]
#: each tick request of the slowed page waits this long [s]: ticks are 0.1 s of run apart, so at 1x
#: the page can play at most 0.1 / 0.3 of the asked rate
SLOW_TICK_S = 0.3


@pytest.fixture(scope="module")
def replay_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    path = tmp_path_factory.mktemp("replay-page") / "run.mcap"
    hook = EpisodeRecorder(path)
    try:
        run_episode("hallway-25", "peek", seed=3, max_time_s=4.0, on_tick=hook)
    finally:
        hook.close()
    yield from serve_app(create_replay_app(path))


def _open(browser: Any, url: str) -> tuple[Any, list[str]]:
    return open_page(browser, url, "body[data-ready='1']", bypass_csp=False)


def test_the_maneuver_strip_has_a_legend(browser: Any, replay_url: str) -> None:
    page, errors = _open(browser, replay_url + "/")
    items = page.locator("#events-legend span").all_inner_texts()
    assert [t.strip() for t in items] == LEGEND
    colours = page.evaluate("[...document.querySelectorAll('#events-legend i')].map((i) => i.style.background)")
    assert len(set(colours)) == len(items)  # one colour each
    page.close()
    assert errors == []


def test_the_replay_server_shows_no_history_link(browser: Any, replay_url: str) -> None:
    assert httpx.get(replay_url + f"/api/replay/{FILE_ID}", timeout=10.0).json()["history"] is False
    assert httpx.get(replay_url + "/api/runs", timeout=10.0).status_code == 404  # there is none
    page, errors = _open(browser, replay_url + "/")
    assert page.locator("#history-link").count() == 1 and not page.is_visible("#history-link")
    page.close()
    assert errors == []


def test_playback_that_cannot_keep_up_shows_the_rate_it_achieves(browser: Any, replay_url: str) -> None:
    page, errors = _open(browser, replay_url + "/")

    def slow(route: Any) -> None:
        time.sleep(SLOW_TICK_S)  # a loaded machine: every tick arrives late
        route.continue_()

    page.route("**/api/replay/file/ticks/*", slow)
    assert not page.is_visible("#pace")
    page.click("#play")
    page.wait_for_selector("#pace:not([hidden])", timeout=15_000)
    # one read of both: the page re-measures the rate while it plays, so two reads can disagree
    rate, text = page.evaluate("[document.body.dataset.achievedRate, document.getElementById('pace').textContent]")
    achieved = float(rate)
    assert 0.0 < achieved < 0.7  # at most 0.1 / 0.3 of 1x, whatever else slows it
    shown = re.fullmatch(r"playing at (\d+\.\d\d)× \(asked 1×\): this machine cannot keep up", text)
    assert shown is not None, text
    assert abs(float(shown.group(1)) - achieved) <= 0.0051  # the same measurement, to two places
    page.click("#play")  # pause: the indicator goes
    assert not page.is_visible("#pace")
    page.close()
    assert errors == []


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Runtime]]:
    settings = fast_settings(data_dir=tmp_path_factory.mktemp("live"), demo=False, tick_hz=20.0, record=True)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner(speed_mps=0.1))
    app = create_app(settings, runtime=runtime)
    for url in serve_app(app):
        with httpx.Client(base_url=url, timeout=10.0) as client:
            client.post("/api/missions", json={"goal": {"x": 19.0, "y": 0.0}})  # minutes away at 0.1 m/s
            recorder = app.state.recordings.recorder
            wait_for(lambda: recorder.current is not None and recorder.ticks_written > 5,  # noqa: B023
                     timeout_s=10.0)
            assert recorder.flush()
            app.state.store.flush()
        yield url, runtime


def test_a_run_in_progress_is_badged_recording_not_truncated(browser: Any, live: tuple[str, Runtime]) -> None:
    url, _ = live
    page, errors = _open(browser, url + "/static/history.html")
    cell = page.locator("#runs tbody tr:nth-child(1) td:last-child")
    assert "recording" in cell.inner_text() and "truncated" not in cell.inner_text()
    page.click("#runs tbody tr:nth-child(1) a.replay")
    page.wait_for_selector("body[data-ready='1']", timeout=10_000)
    assert page.is_visible("#recording") and not page.is_visible("#truncated")
    assert page.get_attribute("body", "data-recording") == "1"
    assert page.is_visible("#history-link")  # the live server has the history
    page.close()
    assert errors == []
