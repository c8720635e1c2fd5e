"""Browser test of the risk-tuning workbench: a tiny job to 100 %, pick a front point, apply it live, open an episode.

Debian's Chromium through Playwright (the shared browser of tests/app/web/chromium.py); skipped without it.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.runtime.loop import Runtime
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_runtime
from tests.app.web.chromium import BROWSER, open_page

pytestmark = BROWSER


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, Runtime]]:
    yield from serve_runtime(Runtime(fast_settings(data_dir=tmp_path), backend=HallwayBackend(),
                                     planner=GoalPlanner(speed_mps=0.6)))


@pytest.fixture
def page(browser: Any, served: tuple[str, Runtime]) -> Iterator[Any]:
    url, _ = served
    page, errors = open_page(browser, url + "/", viewport={"width": 1400, "height": 1300})
    page.wait_for_selector("#tuning-x option", state="attached", timeout=10_000)
    yield page
    page.close()
    assert errors == []


@pytest.mark.slow
def test_a_2x2_job_reaches_100_percent_and_a_front_point_applies_and_opens_its_episode(
    page: Any, served: tuple[str, Runtime], tmp_path: Path
) -> None:
    url, runtime = served
    page.select_option("#tuning-scenario", "overtake")
    for i, (name, lo, hi) in enumerate([("alpha_peek", "0.1", "0.5"), ("eps_peek", "0", "0.1")]):
        page.select_option(f"#tuning-name-{i}", name)
        page.fill(f"#tuning-lo-{i}", lo)
        page.fill(f"#tuning-hi-{i}", hi)
        page.fill(f"#tuning-n-{i}", "2")
    page.fill("#tuning-seeds", "0")
    page.fill("#tuning-max-time", "12")
    page.click("#tuning-start")
    page.wait_for_selector("#tuning-status[data-percent='100'][data-status='succeeded']", timeout=300_000)
    assert float(page.locator("#tuning-progress").evaluate("e => e.value")) == 1.0
    assert "4/4 episodes" in page.locator("#tuning-status").inner_text()

    page.locator("#tuning-plot").scroll_into_view_if_needed()
    target = page.evaluate("tuning.frontPoint(0)")
    assert target is not None and set(target["setting"]) == {"alpha_peek", "eps_peek"}
    page.mouse.click(target["x"], target["y"])
    assert json.loads(page.locator("#tuning-point").get_attribute("data-setting")) == target["setting"]
    page.screenshot(path=str(tmp_path / "tuning.png"))

    before = httpx.get(url + "/api/params").json()
    page.click("#tuning-apply")
    wait_for(lambda: httpx.get(url + "/api/params").json()["version"] > before["version"], timeout_s=5.0)
    after = httpx.get(url + "/api/params").json()
    assert after["version"] == before["version"] + 1  # one params change
    for name, value in target["setting"].items():
        assert after["params"][name] == pytest.approx(value)
    assert runtime.params()["alpha_peek"] == pytest.approx(target["setting"]["alpha_peek"])

    # "open episode": the point's episode re-run recorded, its replay link, the replay page draws it
    [row] = page.locator("#tuning-point li").all()
    key = row.get_attribute("data-key")
    assert "seed 0" in row.inner_text()
    with page.context.expect_page(timeout=120_000) as popup:
        row.locator("button.tuning-open").click()
    link = page.locator(f"#tuning-point li[data-key='{key}'] a.tuning-replay")
    link.wait_for(timeout=120_000)
    href = link.get_attribute("href")
    assert href == f"/static/replay.html?rec=tuning-{key}"
    replay = popup.value  # the replay page opens in a new tab
    assert replay.url == url + href
    replay.wait_for_selector("body[data-ready='1']", timeout=20_000)
    ticks = httpx.get(url + f"/api/replay/tuning-{key}").json()["ticks"]
    assert int(replay.locator("body").get_attribute("data-ticks")) == ticks > 0
    assert (tmp_path / "recordings" / f"tuning-{key}.mcap").is_file()
