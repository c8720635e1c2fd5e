"""Rear approaches measured in pedestrian tracks (training.rear_approach)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from training.rear_approach import approaches_in, main, measure
from training.trajectories import STEP_S


def _scene(follower_speeds_mps: list[float], follower_y_m: list[float]) -> np.ndarray:
    """A leader at 0.6 m/s starting 4 m ahead; a follower with the given per-step speeds and y."""
    steps = len(follower_speeds_mps)
    pos = np.full((steps, 2, 2), np.nan)
    pos[:, 0, 0] = 4.0 + 0.6 * STEP_S * np.arange(steps)
    pos[:, 0, 1] = 0.0
    pos[:, 1, 0] = np.concatenate([[0.0], np.cumsum(follower_speeds_mps[1:]) * STEP_S])
    pos[:, 1, 1] = follower_y_m
    return pos


def test_a_follower_who_slows_behind_a_slower_leader_is_a_slow_approach() -> None:
    speeds = [1.4] * 6 + [0.7] * 14
    events = approaches_in(_scene(speeds, [0.0] * 20))
    assert [e.kind for e in events] == ["slow"]
    event = events[0]
    assert event.onset_gap_m is not None and event.onset_ttc_s is not None
    assert 0.0 < event.onset_ttc_s < 4.0
    assert event.speed_drop_frac > 0.4


def test_a_follower_who_steps_aside_is_a_swerve_and_one_who_keeps_on_is_none() -> None:
    ys = [0.0] * 5 + [0.2 * k for k in range(1, 16)]
    swerve = approaches_in(_scene([1.4] * 20, ys))
    assert [e.kind for e in swerve] == ["swerve"]
    assert swerve[0].lateral_offset_m > 1.0
    straight = approaches_in(_scene([1.4] * 20, [0.0] * 20))
    assert [e.kind for e in straight] == ["none"]


def test_real_scenes_show_faster_walkers_adjusting_early(shared_dir: Path) -> None:
    events, stats = measure(shared_dir / "data" / "eth_ucy")
    assert stats["approaches"] == len(events) > 500
    fraction = stats["fraction"]
    assert isinstance(fraction, dict)
    assert fraction["slow"] + fraction["swerve"] > 0.6  # most adjust before they would touch
    ttc = stats["onset_ttc_s"]
    assert isinstance(ttc, dict) and ttc["p50"] > 1.0


def test_cli_names_a_missing_folder(tmp_path: Path) -> None:
    assert main(["--data", str(tmp_path)]) == 2
