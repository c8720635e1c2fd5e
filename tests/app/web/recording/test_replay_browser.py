"""Replay in the browser: open a recording, step to a tick, the robot is drawn where the file says.

Debian's Chromium through Playwright (tests/app/web/chromium.py); skipped without it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from app.web.replay import create_replay_app
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import read_recording
from tests.app.serving import serve_app
from tests.app.web.chromium import BROWSER, open_page
from tests.recording.helpers import decode_all

pytestmark = BROWSER

ROBOT_RGB = (46, 134, 222)  # draw.js robot fill #2e86de


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay-browser") / "run.mcap"
    hook = EpisodeRecorder(path)
    hook.recorder.flush_period_s = 0.0
    try:
        run_episode("hallway-25", "peek", seed=2, max_time_s=3.0, on_tick=hook)
    finally:
        hook.close()
    return path


def open_replay(browser: Any, url: str) -> tuple[Any, list[str]]:
    return open_page(browser, url + "/", "body[data-ready='1']")


def pixel(page: Any, x_m: float, y_m: float, back_m: float, theta: float) -> tuple[int, int, int]:
    """The map canvas pixel at a world point (moved ``back_m`` behind the heading, off the heading line)."""
    x, y = x_m - back_m * math.cos(theta), y_m - back_m * math.sin(theta)
    rgb = page.evaluate(
        """([x, y]) => { const m = window.replay.map;
             const d = m.ctx.getImageData(Math.round(m.sx(x)), Math.round(m.sy(y)), 1, 1).data;
             return [d[0], d[1], d[2]]; }""", [x, y])
    return tuple(rgb)


def test_stepping_to_a_tick_draws_the_robot_where_the_file_says(browser: Any, recording: Path) -> None:
    tfs = decode_all(read_recording(recording))[topics.TF.name]
    target = 25
    assert tfs[target].translation.x - tfs[0].translation.x > 1.0  # it moved: the two poses differ
    for url in serve_app(create_replay_app(recording)):
        page, errors = open_replay(browser, url)
        assert page.get_attribute("body", "data-ticks") == "30"
        assert page.get_attribute("body", "data-truncated") == "0"
        for step in range(1, target + 1):
            page.click("#step-fwd")
            page.wait_for_function(f"document.body.dataset.tick === '{step}'", timeout=10_000)
        assert page.get_attribute("body", "data-tick") == str(target)
        tf = tfs[target]
        theta = 2 * math.atan2(tf.rotation.z, tf.rotation.w)
        assert pixel(page, tf.translation.x, tf.translation.y, 0.15, theta) == ROBOT_RGB
        first = tfs[0]
        assert pixel(page, first.translation.x, first.translation.y, 0.15, theta) != ROBOT_RGB
        page.fill("#timeline", "0")
        page.wait_for_function("document.body.dataset.tick === '0'", timeout=10_000)
        labels = [p["maneuver"] for p in read_recording(recording).json(topics.PLAN.name)]
        change = next(i for i in range(1, len(labels)) if labels[i] != labels[i - 1])
        page.click("#next-maneuver")
        page.wait_for_function(f"document.body.dataset.tick === '{change}'", timeout=10_000)
        assert page.text_content("#maneuver") == labels[change]
        page.close()
        assert errors == []


def test_a_truncated_recording_opens_and_says_it_is_truncated(browser: Any, recording: Path,
                                                              tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    for url in serve_app(create_replay_app(cut)):
        page, errors = open_replay(browser, url)
        assert page.get_attribute("body", "data-truncated") == "1"
        assert page.is_visible("#truncated")
        assert 0 < int(page.get_attribute("body", "data-ticks")) < 30
        page.close()
        assert errors == []
