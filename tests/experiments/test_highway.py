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


# -- issue 22: the bodies highway-env collides are the discs the planner plans with ---------------


def test_the_robot_collides_as_its_disc_whatever_its_heading() -> None:
    settings = HighwayLanedConfig(density=0.0, lead_gap_m=30.0)
    env = WalkingLanesEnv(settings)
    env.reset(seed=0)
    robot = env.robot
    for heading in (0.0, 0.3, np.pi / 4, 1.0):
        robot.heading = heading
        reach = np.hypot(*(robot.polygon() - robot.position).T)
        assert reach.max() <= settings.robot_radius_m + 1e-9  # a 2 r box reached 0.42 m at its corners
        assert reach.min() >= settings.robot_radius_m * np.cos(np.pi / 16) - 1e-9


def test_agents_are_told_to_the_planner_as_the_disc_they_collide_as() -> None:
    for shape in ("disc", "box"):
        settings = HighwayLanedConfig(density=0.0, lead_gap_m=2.0, agent_shape=shape)
        env = WalkingLanesEnv(settings)
        env.reset(seed=0)
        obs = _Observer(settings, env).observe(0.0)
        agent = env.agents[0]
        reach = np.hypot(*(agent.polygon() - agent.position).T).max()
        assert obs.tracks[0].radius_m == pytest.approx(reach, abs=1e-9)  # covers the body, exactly


def _stand_still(env: WalkingLanesEnv, settings: HighwayLanedConfig, ticks: int) -> None:
    for _ in range(ticks):
        env.step(command_to_action(0.0, 0.0, float(env.robot.speed), settings))


def test_a_walker_in_the_next_lane_passes_a_standing_robot_at_its_own_speed() -> None:
    # The robot stands in lane 0; the only walker walks in lane 1, starting 2 m behind it.
    settings = HighwayLanedConfig(density=0.0, lead_gap_m=30.0)
    env = WalkingLanesEnv(settings)
    env.reset(seed=0)
    walker = env.agents[0]
    walker.position = np.array([ROBOT_START_X_M - 2.0, settings.lane_y_m(1)])
    walker.target_lane_index = walker.lane_index = ("start", "end", 1)
    walker.target_speed = walker.speed = 1.0
    _stand_still(env, settings, 40)
    assert not env.robot.crashed
    assert walker.speed == pytest.approx(1.0, abs=0.05)  # highway-env's 1 m lane margin stopped it behind the robot
    assert walker.position[0] > ROBOT_START_X_M + 1.0


def test_a_walker_behind_the_robot_in_its_lane_brakes_to_a_stand_not_backwards() -> None:
    settings = HighwayLanedConfig(density=0.0, lead_gap_m=30.0)
    env = WalkingLanesEnv(settings)
    env.reset(seed=0)
    walker = env.agents[0]
    walker.position = np.array([ROBOT_START_X_M - 1.0, settings.lane_y_m(0)])
    walker.target_speed = walker.speed = 1.0
    speeds = []
    for _ in range(30):
        _stand_still(env, settings, 1)
        speeds.append(float(walker.speed))
    assert min(speeds) >= 0.0  # highway-env's MIN_SPEED of -40 m/s let walkers back off
    assert speeds[-1] < 0.05 and not env.robot.crashed


def test_peek_no_longer_collides_in_the_issue_22_reproducer() -> None:
    # Seed 7001 of the default laned configuration: peek hit a walker at 6.0 s, labelled PASS,
    # its 0.6 m box's corner swinging into the lane-1 walker beside it (docs/RESULTS.md).
    result = run_highway_episode(make_planner("peek"), HighwayLanedConfig(max_time_s=9.0), seed=7001)
    m = result.metrics
    assert m["outcome"] == "timeout" and not m["env_crashed"]
    assert m["collisions_human"] == 0 and m["min_distance_m"] > 0.0


def test_the_trace_records_every_tick_and_the_gap_between_bodies() -> None:
    from experiments.highway.trace import collision_summary, polygon_gap_m, trace_highway_episode

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert polygon_gap_m(square, square + [1.5, 0.0]) == pytest.approx(0.5)
    assert polygon_gap_m(square, square + [0.5, 0.5]) == 0.0
    settings = HighwayLanedConfig(max_time_s=1.0)
    trace = trace_highway_episode(make_planner("follow"), settings, seed=1)
    assert [t["tick"] for t in trace.ticks] == list(range(10))
    lead = [a for a in trace.ticks[0]["agents"] if a["lane"] == 0 and a["xy"][0] > ROBOT_START_X_M]
    assert lead and lead[0]["seen"] and lead[0]["box_gap_m"] == pytest.approx(lead[0]["disc_gap_m"], abs=0.01)
    assert collision_summary(trace) is None
