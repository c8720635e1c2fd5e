"""Browser tests of what the page says about the robot: holds, missions that chain, the demo toggle.

Debian's Chromium drives the dashboard through Playwright (skipped without
/usr/bin/chromium; the shared browser of tests/app/web/chromium.py). Each
server runs in a thread on a free 127.0.0.1 port, its data in a temporary folder.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from app.runtime.loop import Runtime
from recording.mission import MissionStatus
from safety.governor import Source
from sim.backend import SimBackend
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_runtime
from tests.app.web.chromium import BROWSER, open_dashboard
from tests.scenes import placed_scenario

pytestmark = BROWSER


# -- holds ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def held_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Runtime]]:
    data = tmp_path_factory.mktemp("held")
    yield from serve_runtime(Runtime(fast_settings(data_dir=data, demo=False, tick_hz=10.0),
                                     backend=HallwayBackend(length_m=200.0), planner=GoalPlanner(speed_mps=0.3)))


def chosen_plan_draws(page: Any) -> int:
    """How many times one redraw of the map strokes the chosen plan (blue, 4 px)."""
    return int(page.evaluate("""() => {
        let n = 0;
        map.polyline = (pts, colour, width, alpha) => {
            if (colour === "#2e86de" && width === 4) n += 1;
            return MapView.prototype.polyline.call(map, pts, colour, width, alpha);
        };
        try { map.draw(); } finally { delete map.polyline; }
        return n;
    }"""))


def driving(runtime: Runtime) -> Callable[[], bool]:
    return lambda: (runtime.snapshot.held is None and runtime.snapshot.decision is not None
                    and runtime.snapshot.decision.source == "planner"
                    and runtime.snapshot.decision.command.v_mps > 0.1)


def driving_again(runtime: Runtime, resumed: list[str]) -> Callable[[], bool]:
    """``driving``, resuming (as an operator would) a hold whose cause has gone.

    On a busy machine (the other test worker, the browser) a planner tick can
    stall past its deadline, and any fault holds the robot until a resume, by
    design (no automatic restart). Each hold resumed is noted in ``resumed``,
    at most one resume every half second.
    """
    resumed_at = [0.0]

    def check() -> bool:
        if driving(runtime)():
            return True
        snap = runtime.snapshot
        if (snap.held is not None and snap.held.kind is Source.HOLD and not snap.faults
                and time.monotonic() - resumed_at[0] > 0.5):
            resumed_at[0] = time.monotonic()
            resumed.append(snap.held.reason)
            runtime.set_mode("auto")
        return False

    return check


HOLDS = {
    # kind: (header label, reason the header shows (a prefix), state colour)
    "estop": ("E-STOP", "e-stop latched: operator e-stop", "rgb(208, 2, 27)"),
    "fault": ("FAULT", "fault: axis 1 heartbeat lost", "rgb(192, 57, 43)"),
    "deadline": ("FAULT", "fault: planner ", "rgb(192, 57, 43)"),
    "hold": ("ON HOLD", "on hold after e-stop: resume to drive", "rgb(214, 137, 16)"),
    "timeout": ("NO COMMAND", "no fresh teleop command", "rgb(82, 96, 109)"),
}


@pytest.mark.parametrize("case", list(HOLDS))
def test_the_header_the_plan_and_the_faults_show_each_hold(
    browser: Any, held_server: tuple[str, Runtime], case: str
) -> None:
    url, runtime = held_server
    backend: HallwayBackend = runtime.backend  # type: ignore[assignment]
    planner: GoalPlanner = runtime.planner  # type: ignore[assignment]
    with runtime.lock:
        if runtime.missions.active is None:
            runtime.add_mission(190.0, 0.0, 0.5)
    resumed: list[str] = []
    try:
        wait_for(driving_again(runtime, resumed), timeout_s=15.0)
    except pytest.fail.Exception:
        held = runtime.snapshot.held
        pytest.fail(f"not driving within 15 s: held {held}, faults {runtime.snapshot.faults}, resumed {resumed}")
    page, errors = open_dashboard(browser, url, timeout_ms=20_000)
    try:
        page.wait_for_function("document.getElementById('maneuver').textContent === 'CRUISE'", timeout=15_000)
        assert page.locator("#map").get_attribute("data-plan-state") == "live"
        assert chosen_plan_draws(page) == 1

        if case == "estop":
            page.click("#estop")
        elif case == "fault":
            backend.fault = "axis 1 heartbeat lost"
        elif case == "deadline":
            planner.delay_s = 2.5 / runtime.settings.tick_hz  # each plan over two periods
        elif case == "hold":
            page.click("#estop")
            page.wait_for_selector("#maneuver.held-estop", timeout=15_000)
            page.click("#estop-reset")
        else:
            page.click("#mode-teleop")
        kind = "fault" if case == "deadline" else case
        label, reason, colour = HOLDS[case]
        page.wait_for_selector(f"#maneuver.held-{kind}", timeout=20_000)
        header = page.locator("#maneuver")
        assert header.inner_text() == label and header.get_attribute("data-state") == kind
        assert page.evaluate("getComputedStyle(document.getElementById('maneuver')).backgroundColor") == colour
        page.wait_for_function(
            f"document.getElementById('state-reason').textContent.startsWith({reason!r})", timeout=15_000)
        assert page.locator("#map").get_attribute("data-plan-state") == "held"
        assert page.locator("#plan-card").get_attribute("data-plan-state") == "held"
        assert chosen_plan_draws(page) == 0
        shown = page.locator("#faults").inner_text()
        assert (reason.removeprefix("fault: ") if kind == "fault" else f"{label}: {reason}") in shown
        assert page.locator("#source-pill").inner_text() == f"source: {kind}"
    finally:
        backend.fault = ""
        planner.delay_s = 0.0
        wait_for(lambda: not runtime.snapshot.faults, timeout_s=15.0)  # a slow tick may still be out
        runtime.reset_estop()
        runtime.set_mode("auto")
    # released: the maneuver and the plan are back
    page.wait_for_function("document.getElementById('maneuver').textContent === 'CRUISE'", timeout=20_000)
    assert page.locator("#map").get_attribute("data-plan-state") == "live"
    assert page.locator("#state-reason").inner_text() == ""
    page.close()
    assert errors == []


# -- missions chain, the demo comes back ---------------------------------------------------------


@pytest.fixture(scope="module")
def sim_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Runtime]]:
    data = tmp_path_factory.mktemp("sim")
    # nobody in the way: the fake planner drives straight at its goal
    yield from serve_runtime(Runtime(fast_settings(data_dir=data, demo=True), planner=GoalPlanner(speed_mps=1.5),
                                     backend=SimBackend(placed_scenario(()), missions=True)))


@pytest.mark.slow
def test_goals_clicked_one_after_another_both_succeed_and_the_demo_comes_back(
    browser: Any, sim_server: tuple[str, Runtime]
) -> None:
    url, runtime = sim_server
    page, errors = open_dashboard(browser, url, timeout_ms=20_000)
    try:
        page.wait_for_function("document.getElementById('demo-toggle').checked", timeout=15_000)

        def operator_missions() -> list[Any]:
            with runtime.lock:
                return [m for m in runtime.missions.all() if not m.demo]

        box = page.locator("#map").bounding_box()
        for n in (1, 2):
            page.mouse.click(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2)
            wait_for(lambda n=n: len(operator_missions()) == n, timeout_s=15.0)
            page.wait_for_function(
                f"document.getElementById('faults').textContent.includes('goal {operator_missions()[-1].mission_id}')",
                timeout=15_000)
            assert "409" not in page.locator("#faults").inner_text()
            wait_for(lambda: operator_missions()[-1].status.finished, timeout_s=30.0)
            assert operator_missions()[-1].status is MissionStatus.SUCCEEDED
        assert [m.reason for m in operator_missions()] == ["", ""]
        assert not runtime.backend.done
        assert not page.locator("#demo-toggle").is_checked()  # a goal turned the demo off

        # the world keeps running with nothing to do
        t0 = float(page.locator("#time-label").inner_text().split()[2])
        page.wait_for_function(
            f"Number(document.getElementById('time-label').textContent.split(' ')[2]) > {t0 + 0.5}",
            timeout=15_000)

        page.click("#demo-toggle")
        wait_for(lambda: runtime.demo, timeout_s=15.0)

        def demo_running() -> bool:
            with runtime.lock:
                active = runtime.missions.active
            return active is not None and active.demo

        wait_for(demo_running, timeout_s=15.0)
        page.wait_for_function("document.getElementById('mission').textContent.includes('(demo)')", timeout=15_000)
        assert page.locator("#demo-toggle").is_checked()
    finally:
        page.close()
    assert errors == []
