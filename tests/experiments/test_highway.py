"""The highway-env adapter: action conversion, observations, and a planner driving in it."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import experiments.highway as highway
from experiments.highway import HighwayLanedConfig, HighwayUnavailableError, require_highway
from planner.registry import make_planner

pytest.importorskip("highway_env")

from experiments.highway.env import ROBOT_START_X_M, WalkingLanesEnv, command_to_action  # noqa: E402
from experiments.highway.episode import _Observer, run_highway_episode  # noqa: E402


def test_missing_extra_gives_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.import_module

    def fake(name: str, package: str | None = None) -> object:
        if name == "highway_env":
            raise ImportError("No module named 'highway_env'")
        return real(name, package)

    monkeypatch.setattr(highway.importlib, "import_module", fake)
    with pytest.raises(HighwayUnavailableError, match=r"peekpass\[highway\]"):
        require_highway()


def test_unicycle_command_becomes_the_commanded_motion() -> None:
    settings = HighwayLanedConfig(density=0.0, lead_gap_m=30.0)  # only a far-away walker
    env = WalkingLanesEnv(settings)
    env.reset(seed=0)
    robot = env.robot
    for _ in range(10):  # speed up to 1.5 m/s first
        env.step(command_to_action(1.5, 0.0, float(robot.speed), settings))
    assert robot.speed == pytest.approx(1.5, abs=0.05)
    heading0 = float(robot.heading)
    for _ in range(10):
        env.step(command_to_action(1.5, 0.4, float(robot.speed), settings))
    assert not robot.crashed
    assert (float(robot.heading) - heading0) / 1.0 == pytest.approx(0.4, rel=0.1)


def test_the_walker_ahead_hides_the_cells_behind_it() -> None:
    settings = HighwayLanedConfig(density=0.0, lead_gap_m=2.0)
    env = WalkingLanesEnv(settings)
    env.reset(seed=0)
    obs = _Observer(settings, env).observe(0.0)
    assert len(obs.tracks) == 1
    lead = obs.tracks[0].position_W
    assert lead[0] == pytest.approx(ROBOT_START_X_M + 2.0, abs=0.1)
    row, col = obs.grid.world_to_cell(np.array([[lead[0] + 1.5, lead[1]], [lead[0] + 1.5, lead[1] + 2.0]]))
    assert not obs.visible[row[0], col[0]]  # straight behind the walker
    assert obs.visible[row[1], col[1]]  # the free lane beside it
    assert obs.static_occupied.shape == obs.visible.shape


def test_follow_stays_behind_the_slow_walker_without_collision() -> None:
    result = run_highway_episode(make_planner("follow"), HighwayLanedConfig(max_time_s=6.0), seed=1)
    m = result.metrics
    assert m["collisions_human"] == 0 and not m["env_crashed"]
    assert m["min_distance_m"] > 0.3
    lane = HighwayLanedConfig().lane_y_m(0)
    assert np.all(np.abs(result.states[:, 1] - lane) < 0.2)
    assert m["avg_speed"] < 0.8  # the lane's walkers go 0.5 m/s +- 10 %


def test_peek_gets_past_the_slow_walker_faster_than_follow() -> None:
    settings = HighwayLanedConfig(max_time_s=8.0)
    follow = run_highway_episode(make_planner("follow"), settings, seed=2).metrics
    peek = run_highway_episode(make_planner("peek"), settings, seed=2).metrics
    assert peek["avg_speed"] > 1.5 * follow["avg_speed"]
