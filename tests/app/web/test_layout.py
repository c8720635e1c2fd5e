"""The dashboard lays out without clipping at 1024x768, 1280x720 and 1920x1080.

At each size no two card boxes intersect, no card's content is clipped (its
scroll size fits its box) and the page does not scroll sideways. The backend
reports the simulator's full set of episode metrics, so the Live metrics card
is as long and as wide as on a real server. Debian's Chromium through
Playwright (tests/app/web/chromium.py).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from app.runtime.loop import Runtime
from app.web.main import create_app
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_app
from tests.app.web.chromium import BROWSER

pytestmark = BROWSER

#: the simulator's episode metrics (sim.metrics), with values as wide as a run's
SIM_METRICS: dict[str, Any] = {
    "elapsed_s": 123.456, "avg_speed": 2.097, "path_length_m": 112.074, "min_distance_m": 0.849,
    "collisions_human": 0, "collisions_wall": 0, "personal_space_violations": 12,
    "human_path_changes": 3, "peeks": 4, "failed_peeks": 1, "rear_dodges": 0, "late_detections": 2,
    "hidden_collisions": 0, "hidden_ps_entries": 0, "blind_overspeed": 0, "jerk": 9.503,
    "outcome": "timeout", "seed": 1000, "human_speed": 1.25, "width_m": 3.0, "density": 2.0,
}
#: where each card is, and what it is called in a failure
CARDS_JS = """() => {
  const cards = [...document.querySelectorAll('.card, .map-panel')]
    .filter((c) => !c.parentElement.closest('.card, .map-panel'));
  const name = (c) => ((c.querySelector('h2') || {}).textContent || c.className).trim().slice(0, 24);
  return { page: [document.documentElement.scrollWidth, window.innerWidth],
    cards: cards.map((c) => { const r = c.getBoundingClientRect();
      return { name: name(c), box: [r.left, r.top, r.right, r.bottom],
               scroll: [c.scrollWidth, c.scrollHeight], client: [c.clientWidth, c.clientHeight] }; }) };
}"""


class SimMetricsBackend(HallwayBackend):
    """The fake hallway reporting the simulator's metrics."""

    def metrics(self) -> dict[str, Any]:
        return {**SIM_METRICS, "elapsed_s": self.time_s}


@pytest.fixture(scope="module")
def served() -> Iterator[str]:
    runtime = Runtime(fast_settings(), backend=SimMetricsBackend(), planner=GoalPlanner(speed_mps=0.6))
    yield from serve_app(create_app(runtime.settings, runtime=runtime))


def _intersect(a: list[float], b: list[float]) -> bool:
    return a[0] < b[2] - 0.5 and b[0] < a[2] - 0.5 and a[1] < b[3] - 0.5 and b[1] < a[3] - 0.5


@pytest.mark.parametrize(("width", "height"), [(1024, 768), (1280, 720), (1920, 1080)])
def test_no_card_overlaps_another_or_clips_its_content(browser: Any, served: str, width: int, height: int) -> None:
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(served + "/")
    page.wait_for_selector("body[data-connected='1']", timeout=10_000)
    page.wait_for_selector("#metrics-table tr:nth-child(20)", timeout=10_000)  # the long metrics list is in
    page.wait_for_selector("#sliders .slider", timeout=10_000)
    page.wait_for_selector("#tuning select", timeout=10_000)
    layout = page.evaluate(CARDS_JS)
    cards = layout["cards"]
    names = [c["name"] for c in cards]
    assert len(cards) == 9 and "Live metrics" in names and "Speed" in names, names
    overlaps = [(a["name"], b["name"]) for i, a in enumerate(cards) for b in cards[i + 1:]
                if _intersect(a["box"], b["box"])]
    assert overlaps == []
    clipped = [c for c in cards if c["scroll"][0] > c["client"][0] + 1 or c["scroll"][1] > c["client"][1] + 1]
    assert clipped == []
    assert layout["page"][0] <= layout["page"][1]  # no sideways scrolling
    page.close()
