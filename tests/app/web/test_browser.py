"""Browser tests: Debian's Chromium drives the dashboard through Playwright.

Skipped when /usr/bin/chromium is absent (``make browser-deps`` installs it).
The server runs in a thread on a free 127.0.0.1 port over the fake hallway; the
browser is the test process's shared Chromium (tests/app/web/chromium.py).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from app.runtime.loop import Runtime
from planner.state import RobotState
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_runtime
from tests.app.web.chromium import BROWSER, open_dashboard, open_page

pytestmark = BROWSER


@pytest.fixture(scope="module")
def served() -> Iterator[tuple[str, Runtime]]:
    # a 2 s teleop timeout: a browser starved of CPU (a loaded CI machine) may repeat a held
    # key late; the timeout itself is tested with an injected clock (test_teleop_timeout.py)
    yield from serve_runtime(Runtime(fast_settings(teleop_timeout_s=2.0), backend=HallwayBackend(),
                                     planner=GoalPlanner(speed_mps=0.6)))


@pytest.fixture
def page(browser: Any, served: tuple[str, Runtime]) -> Iterator[Any]:
    url, runtime = served
    page, errors = open_dashboard(browser, url)
    yield page
    page.close()
    assert errors == []
    runtime.reset_estop()
    runtime.set_mode("auto")


def test_page_loads_and_canvas_draws(page: Any) -> None:
    assert page.locator("#conn").inner_text() == "connected"
    page.wait_for_function("map.grid !== null", timeout=5_000)
    colours = page.evaluate("""() => {
        const c = document.getElementById('map');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        const seen = new Set();
        for (let i = 0; i < d.length; i += 97 * 4) seen.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
        return seen.size;
    }""")
    assert colours > 5  # more than a blank background: grid, robot, plan
    assert page.locator("#maneuver").inner_text() == "CRUISE"
    assert page.locator("#cost-table").inner_text().count("rho") == 1


def test_alpha_slider_changes_params(page: Any, served: tuple[str, Runtime]) -> None:
    url, runtime = served

    def alpha() -> float:
        return float(httpx.get(url + "/api/params").json()["params"]["alpha_peek"])

    before = alpha()
    slider = page.locator("#p-alpha_peek")
    slider.focus()
    for _ in range(10):
        page.keyboard.press("ArrowRight")
    shown = float(page.locator("#p-alpha_peek").input_value())
    assert shown > before + 0.05
    wait_for(lambda: alpha() == pytest.approx(shown), timeout_s=3.0)
    wait_for(lambda: runtime.snapshot.params["alpha_peek"] > before + 0.05, timeout_s=1.0)


def test_click_on_map_sends_a_goal(page: Any, served: tuple[str, Runtime]) -> None:
    _, runtime = served
    box = page.locator("#map").bounding_box()
    expected = page.evaluate(
        f"() => map.clientToWorld({box['x'] + box['width'] * 0.6}, {box['y'] + box['height'] / 2})"
    )
    page.mouse.click(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2)

    def goal_posted() -> bool:
        with runtime.lock:
            return any(not m.demo for m in runtime.missions.all())

    wait_for(goal_posted, timeout_s=3.0)
    with runtime.lock:
        mission = [m for m in runtime.missions.all() if not m.demo][-1]
    # the view follows the robot (0.6 m/s), so the map may shift a little before the click lands
    assert mission.goal_x_m == pytest.approx(expected["x"], abs=0.3)
    assert mission.goal_y_m == pytest.approx(expected["y"], abs=0.05)


def test_estop_button_stops_the_robot(page: Any, served: tuple[str, Runtime]) -> None:
    _, runtime = served
    runtime.set_mode("auto")
    with runtime.lock:
        runtime.add_mission(18.0, 0.0, 0.5)
    wait_for(lambda: runtime.snapshot.decision is not None
             and runtime.snapshot.decision.command.v_mps > 0.1, timeout_s=3.0)
    page.click("#estop")
    wait_for(lambda: runtime.snapshot.obs is not None and runtime.snapshot.obs.robot.v_mps == 0.0,
             timeout_s=5.0)
    assert runtime.snapshot.estop
    page.wait_for_selector("#estop.latched", timeout=2_000)
    time.sleep(0.3)
    assert runtime.snapshot.obs is not None and runtime.snapshot.obs.robot.v_mps == 0.0


def test_holding_w_drives_and_letting_go_stops(page: Any, served: tuple[str, Runtime]) -> None:
    _, runtime = served
    page.click("#mode-teleop")
    wait_for(lambda: runtime.governor.mode == "teleop", timeout_s=10.0)
    # the earlier tests' missions may have driven the robot up to the standing person, whose
    # separation clamp then caps any forward command: the fake hallway's robot starts over
    with runtime.lock:
        assert isinstance(runtime.backend, HallwayBackend)
        runtime.backend.robot = RobotState(1.0, 0.0, 0.0)
    page.locator("#map").hover()
    page.keyboard.down("w")
    try:
        wait_for(lambda: runtime.snapshot.decision is not None
                 and runtime.snapshot.decision.source == "teleop"
                 and runtime.snapshot.decision.command.v_mps > 0.3, timeout_s=10.0)
    finally:
        page.keyboard.up("w")
    # the page sends a stop and stops repeating (the teleop timeout, counted in ticks with
    # an injected clock, is tested in tests/app/runtime/test_teleop_timeout.py)
    wait_for(lambda: runtime.snapshot.decision is not None
             and runtime.snapshot.decision.command.v_mps == 0.0, timeout_s=5.0, step_s=0.005)
    seq = runtime.snapshot.seq
    wait_for(lambda: runtime.snapshot.seq >= seq + 10, timeout_s=10.0)
    assert runtime.snapshot.decision is not None
    assert runtime.snapshot.decision.command.v_mps == 0.0  # and it stays stopped


@pytest.fixture(scope="module")
def served_nopeek() -> Iterator[tuple[str, Runtime]]:
    """The real peek-off planner (c3 = 1e4) over the fake hallway."""
    yield from serve_runtime(Runtime(fast_settings(planner="nopeek", tick_hz=10.0), backend=HallwayBackend()))


def test_nopeek_c3_slider_shows_the_servers_value_and_other_sliders_leave_it(
    browser: Any, served_nopeek: tuple[str, Runtime]
) -> None:
    from planner.config import NOPEEK_C3

    url, runtime = served_nopeek
    assert runtime.planner_name == "nopeek" and runtime.params()["c3"] == NOPEEK_C3

    def params() -> dict[str, Any]:
        return dict(httpx.get(url + "/api/params").json()["params"])

    before = params()
    page, errors = open_page(browser, url + "/", "[data-param='c3']")
    try:
        c3 = page.locator("[data-param='c3']")
        assert float(c3.get_attribute("data-value") or "nan") == NOPEEK_C3
        assert page.locator("#p-c3-out").inner_text() == "10000"
        assert c3.get_attribute("data-scale") == "symlog"
        # every slider carries its parameter's name and the server's value
        for name in ("alpha_peek", "eps_peek", "alpha_coll", "c1", "c2", "c3"):
            value = page.locator(f"[data-param='{name}']").get_attribute("data-value")
            assert float(value or "nan") == pytest.approx(params()[name]), name

        alpha = page.locator("[data-param='alpha_peek']")
        alpha.focus()
        for _ in range(5):
            page.keyboard.press("ArrowRight")
        wait_for(lambda: params()["alpha_peek"] > before["alpha_peek"] + 0.03, timeout_s=3.0)
        after = params()
        assert after["c3"] == NOPEEK_C3
        assert {k for k in after if after[k] != before[k]} == {"alpha_peek"}

        # touching c3 itself moves it one step from 1e4, not to a page-side maximum
        c3.focus()
        page.keyboard.press("ArrowRight")
        wait_for(lambda: params()["c3"] != NOPEEK_C3, timeout_s=3.0)
        assert NOPEEK_C3 < params()["c3"] < 1.05 * NOPEEK_C3
    finally:
        page.close()
        runtime.update_params({"c3": NOPEEK_C3, "alpha_peek": before["alpha_peek"]})
    assert errors == []


def test_predictor_picker_switches_the_live_predictor_and_the_metrics_show_it(
    browser: Any, served_nopeek: tuple[str, Runtime]
) -> None:
    url, runtime = served_nopeek
    page, errors = open_page(browser, url + "/")
    try:
        page.wait_for_selector("#predictor-select option[value='resmix']", state="attached", timeout=10_000)
        picker = page.locator("#predictor-select")
        options = picker.locator("option").all_inner_texts()
        assert options == ["cv", "sgan", "resmix"] and picker.input_value() == "cv"
        picker.select_option("resmix")
        wait_for(lambda: httpx.get(url + "/api/params").json()["params"]["predictor"] == "resmix", timeout_s=5.0)
        wait_for(lambda: runtime.snapshot.predictor == "resmix", timeout_s=10.0)
        row = page.locator("#metrics-table tr", has_text="predictor")
        page.wait_for_function(
            "[...document.querySelectorAll('#metrics-table tr')].some((r) => r.innerText.includes('resmix'))",
            timeout=10_000,
        )
        assert "resmix" in row.first.inner_text()
    finally:
        page.close()
        runtime.update_params({"predictor": "cv"})
    assert errors == []


def test_the_failsafe_front_and_contingency_are_drawn(page: Any) -> None:
    """The planner's reachable front (5 cells) and stored contingency (6 points) reach the canvas,
    and the failsafe layer's checkbox takes them off it."""
    page.wait_for_function("document.getElementById('map').dataset.contingencyPoints === '6'", timeout=10_000)
    canvas = page.locator("#map")
    assert canvas.get_attribute("data-front-points") == "5"
    assert canvas.get_attribute("data-contingency-running") == "0"
    page.locator("#layers input[data-layer='failsafe']").uncheck()
    page.wait_for_function("document.getElementById('map').dataset.contingencyPoints === '0'", timeout=10_000)
    assert canvas.get_attribute("data-front-points") == "0"
    page.locator("#layers input[data-layer='failsafe']").check()
    page.wait_for_function("document.getElementById('map').dataset.frontPoints === '5'", timeout=10_000)
