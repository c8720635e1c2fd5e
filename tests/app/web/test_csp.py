"""The app's pages under their Content-Security-Policy, and hostile recorded strings.

A recording whose metadata and metric names hold markup (``<img src=x
onerror=...>``) must show that markup as text in the replay page: with the
policy, and with the policy bypassed (the pages' own escaping alone). The live
dashboard and the history page must work under the policy with no violation.
Debian's Chromium through Playwright (tests/app/web/chromium.py).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from app.runtime.loop import Runtime
from app.web.csp import CONTENT_SECURITY_POLICY
from app.web.main import create_app
from app.web.replay import create_replay_app
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_app
from tests.app.web.chromium import BROWSER, VIOLATIONS

pytestmark = BROWSER

#: markup that runs script when inserted as HTML
PAYLOAD = '<img src=x onerror="document.body.dataset.pwned=1">'


def _hostile_copy(source: Path, target: Path) -> None:
    """``source`` rewritten with ``PAYLOAD`` in every metadata value and as a metric name."""
    with source.open("rb") as f_in, target.open("wb") as f_out:
        reader = make_reader(f_in)
        summary = reader.get_summary()
        assert summary is not None
        writer = Writer(f_out)
        writer.start()
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                    c.metadata) for cid, c in summary.channels.items()}
        for meta in reader.iter_metadata():
            writer.add_metadata(meta.name, {k: PAYLOAD for k in meta.metadata})
        for _schema, channel, message in reader.iter_messages():
            data = message.data
            if channel.topic == topics.METRICS.name:
                body = json.loads(data)
                body["metrics"][PAYLOAD] = 1
                data = json.dumps(body).encode()
            writer.add_message(channel_ids[channel.id], message.log_time, data, message.publish_time)
        writer.finish()


@pytest.fixture(scope="module")
def hostile_replay(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    folder = tmp_path_factory.mktemp("hostile")
    hook = EpisodeRecorder(folder / "run.mcap")
    try:
        run_episode("hallway-25", "peek", seed=2, max_time_s=1.0, on_tick=hook)
    finally:
        hook.close()
    _hostile_copy(folder / "run.mcap", folder / "hostile.mcap")
    yield from serve_app(create_replay_app(folder / "hostile.mcap"))


@pytest.fixture(scope="module")
def live() -> Iterator[str]:
    runtime = Runtime(fast_settings(), backend=HallwayBackend(), planner=GoalPlanner(speed_mps=0.6))
    yield from serve_app(create_app(runtime.settings, runtime=runtime))


def _open(browser: Any, url: str, ready: str, *, bypass_csp: bool = False) -> tuple[Any, list[str]]:
    page = browser.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=bypass_csp)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None)
    page.add_init_script(VIOLATIONS)
    page.goto(url)
    page.wait_for_selector(ready, timeout=15_000)
    return page, errors


@pytest.mark.parametrize("bypass_csp", [False, True], ids=["with-policy", "escaping-alone"])
def test_markup_in_a_recording_is_shown_as_text_and_runs_no_script(
        browser: Any, hostile_replay: str, bypass_csp: bool) -> None:
    assert httpx.get(hostile_replay + "/", timeout=10.0).headers["content-security-policy"] \
        == CONTENT_SECURITY_POLICY
    page, errors = _open(browser, hostile_replay + "/?rec=file", "body[data-ready='1']", bypass_csp=bypass_csp)
    page.wait_for_selector("#metrics-table tr", timeout=10_000)
    assert page.locator("img").count() == 0  # nothing was parsed as markup
    assert page.evaluate("document.body.dataset.pwned") is None
    meta = page.locator("#meta-table").inner_text()
    assert meta.count(PAYLOAD) == 7  # scenario, seed, planner, predictor, commit, created, run_id
    assert PAYLOAD in page.locator("#metrics-table").inner_text()
    assert page.evaluate("window.__csp") == [] and errors == []
    page.close()


def test_the_dashboard_works_under_the_policy(browser: Any, live: str) -> None:
    assert httpx.get(live + "/", timeout=10.0).headers["content-security-policy"] == CONTENT_SECURITY_POLICY
    page, errors = _open(browser, live + "/", "body[data-connected='1']")
    page.wait_for_selector("#cost-table tr", timeout=10_000)  # frames arrive over the WebSocket
    page.wait_for_selector("#sliders .slider input[type=range]", timeout=10_000)
    assert page.locator("#planner-select option").count() >= 1
    assert page.evaluate("window.__csp") == [] and errors == []
    page.close()


def test_the_history_page_works_under_the_policy(browser: Any, live: str) -> None:
    page, errors = _open(browser, live + "/static/history.html", "body[data-ready='1']")
    assert page.evaluate("window.__csp") == [] and errors == []
    page.close()
