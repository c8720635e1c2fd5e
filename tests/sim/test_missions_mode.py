"""SimBackend with ``missions=True`` (what ``peekpass serve`` builds): goals are legs of one episode.

Reaching a goal ends the leg, not the episode; each leg's metrics and time
limit run from its ``set_goal``; a contact ends the episode only when it is
the robot's doing (a wall, or a person it drives towards). The default
(experiments) keeps one goal that ends the episode.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.state import Command, RobotState
from sim.backend import SimBackend
from sim.scenarios import HumanSpec
from tests.scenes import placed_scenario


def _steps(sim: SimBackend, n: int, command: Command, dt: float = 0.1) -> None:
    for _ in range(n):
        sim.send(command)
        sim.advance(dt)


def _drive_to_x(sim: SimBackend, x_m: float, speed: float = 1.0, limit: int = 400) -> int:
    """Drive straight ahead until the goal is reached or x passes ``x_m``; returns the ticks."""
    for tick in range(limit):
        if sim.goal_reached or sim.robot_state.x_m > x_m or sim.done:
            return tick
        sim.send(Command(speed, 0.0))
        sim.advance(0.1)
    return limit


def test_without_a_goal_nothing_is_driven_to_and_the_world_runs() -> None:
    walker = HumanSpec(x_m=10.0, y_m=0.75, direction=1, speed_mps=1.0, lane_y_m=0.75)
    sim = SimBackend(placed_scenario((walker,)), missions=True)
    assert sim.observe().goal_W is None and sim.goal_reached is False
    before = sim.humans_W.copy()
    _steps(sim, 50, Command.stop())  # longer than nothing: no leg, no time limit
    assert not sim.done and sim.time_s == pytest.approx(5.0)
    assert sim.humans_W[0, 0] > before[0, 0] + 3.0


def test_reaching_a_goal_ends_the_leg_not_the_episode_and_the_next_leg_counts_from_its_start() -> None:
    sim = SimBackend(placed_scenario(()), missions=True)
    sim.set_goal((6.0, -0.75), 0.5)
    _drive_to_x(sim, 8.0)
    first = sim.metrics()
    assert sim.goal_reached and not sim.done and sim.outcome is None
    assert first["success"] is True and first["outcome"] == "success"
    assert first["time_to_goal_s"] == first["elapsed_s"] and first["time_to_goal_s"] > 2.0
    t_first = sim.time_s
    _steps(sim, 10, Command.stop())  # the world keeps running between legs; the leg's metrics stay
    assert sim.time_s == pytest.approx(t_first + 1.0) and sim.metrics() == first
    x_start = sim.robot_state.x_m
    sim.set_goal((9.0, -0.75), 0.5)
    fresh = sim.metrics()
    assert sim.goal_reached is False and fresh["success"] is False and fresh["elapsed_s"] == 0.0
    _drive_to_x(sim, 11.0)
    second = sim.metrics()
    assert sim.goal_reached and second["success"] is True and not sim.done
    # from the leg's own start, not the episode's: ~2.5 m at up to 1 m/s
    assert 2.0 < second["time_to_goal_s"] < 4.0 < sim.time_s
    assert second["path_length_m"] == pytest.approx(sim.robot_state.x_m - x_start, abs=0.1)


def test_the_goal_counts_within_the_missions_tolerance() -> None:
    sim = SimBackend(placed_scenario(()), missions=True)
    sim.set_goal((6.0, -0.75), 1.0)
    _drive_to_x(sim, 8.0)
    assert sim.goal_reached and sim.robot_state.x_m == pytest.approx(5.0, abs=0.15)


def test_the_time_limit_runs_from_each_goal() -> None:
    sim = SimBackend(placed_scenario((), max_time_s=3.0), missions=True)
    _steps(sim, 40, Command.stop())  # 4 s idle: no goal, no limit
    assert not sim.done
    sim.set_goal((20.0, -0.75), 0.5)
    _steps(sim, 29, Command.stop())
    assert not sim.done
    _steps(sim, 1, Command.stop())
    assert sim.done and sim.outcome == "timeout" and sim.metrics()["success"] is False


def test_a_wall_contact_ends_the_episode() -> None:
    sim = SimBackend(placed_scenario((), robot_start=(2.0, 0.0, np.pi / 2)), missions=True)
    sim.set_goal((2.0, 1.45), 0.05)
    _steps(sim, 30, Command(1.0, 0.0))
    assert sim.done and sim.outcome == "collision" and sim.metrics()["collisions_wall"] == 1


def test_driving_into_a_standing_person_ends_the_episode() -> None:
    standing = HumanSpec(x_m=4.0, y_m=-0.75, direction=1, speed_mps=0.0, lane_y_m=-0.75)
    sim = SimBackend(placed_scenario((standing,)), missions=True)
    sim.set_goal((20.0, -0.75), 0.5)
    _steps(sim, 40, Command(1.5, 0.0))
    assert sim.done and sim.outcome == "collision" and sim.metrics()["collisions_human"] == 1


@pytest.mark.parametrize("missions", [False, True])
def test_a_walker_bumping_into_the_standing_robot_ends_nothing(missions: bool) -> None:
    """In a 1.6 m hallway the walker cannot pass: it walks into the robot, which stands still.

    A contact with the robot at rest is passive safety's allowed case: it is counted, and it
    ends neither a mission nor an experiment (only a contact with the robot moving does)."""
    walker = HumanSpec(x_m=8.0, y_m=0.0, direction=-1, speed_mps=1.2, lane_y_m=0.0)
    sim = SimBackend(placed_scenario((walker,), robot_start=(4.0, 0.0, 0.0), width_m=1.6), missions=missions)
    sim.set_goal((1.0, 0.0), 0.5)
    _steps(sim, 60, Command.stop())
    assert sim.metrics()["collisions_human"] == 1
    assert sim.metrics()["at_rest_contacts"] == 1 and sim.metrics()["at_fault_contacts"] == 0
    assert not sim.done and sim.outcome is None


def test_hardware_in_the_loop_pose_counts_too() -> None:
    sim = SimBackend(placed_scenario(()), missions=True)
    sim.set_goal((3.0, 1.0), 0.5)
    sim.set_robot_state(RobotState(3.1, 0.9, 0.0))
    sim.advance(0.1)
    assert sim.goal_reached and not sim.done and sim.metrics()["success"] is True
