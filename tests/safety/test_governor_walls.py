"""The governor's fail-safe by a wall (safety.law): a command refused only for a wall is steered.

Slowing along the commanded arc keeps its curvature, so a planner that keeps asking for the
same arc into a wall (a baseline a few centimetres from it) would be slowed to rest and held
there for good. The scene is the planner's door hallway with the door far off (``y = -1.5`` is
the right wall; nothing hidden is near), the robot 5 cm from that wall, heading a little into
it, as CADRL drives in ``demo-oncoming``; it follows each sent command exactly, at 10 Hz.
"""

from __future__ import annotations

import math

import numpy as np

from planner.config import PlannerParams
from planner.failsafe import FailsafeLimits, check_motion, first_step
from planner.state import Command, Observation, RobotState
from planner.synthetic import door_observation
from safety import SafetyGovernor, SafetyLimits, Source

TICK_S = 0.1
RADIUS = 0.3
WALL_Y = -1.5
LIMITS = FailsafeLimits.from_params(PlannerParams(), v_max_mps=3.0, robot_radius_m=RADIUS)
#: 5 cm from the wall at 1 m/s, heading 7 degrees into it (braking straight on would reach it).
BY_THE_WALL = RobotState(5.0, WALL_Y + RADIUS + 0.05, -math.radians(7.0), 1.0)


def governor() -> SafetyGovernor:
    return SafetyGovernor(SafetyLimits(accel_max_mps2=1e6, ang_accel_max_radps2=1e6))


def hallway(robot: RobotState, time_s: float = 0.0) -> Observation:
    return door_observation(robot, door_x_m=45.0, time_s=time_s, range_m=10.0)


def test_a_command_refused_only_for_a_wall_keeps_its_speed_and_turns_off_the_wall() -> None:
    obs = hallway(BY_THE_WALL)
    asked = Command(1.0, 0.0)
    verdict = check_motion(obs, asked, LIMITS)
    assert not verdict.admissible and verdict.margin_s > 0.0  # refused, and not for anyone hidden
    gov = governor()
    gov.planner_command(asked, 0.0)
    d = gov.govern(0.0, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert d.source is Source.PLANNER and d.failsafe_steered and d.failsafe_clipped
    assert d.command.v_mps == asked.v_mps and d.command.omega_radps > 0.0  # left: away from the right wall
    assert check_motion(obs, d.command, LIMITS).admissible
    assert any(r.startswith("fail-safe steer") for r in d.reasons)
    assert (gov.failsafe_clips, gov.failsafe_steers) == (1, 1)


def test_a_planner_asking_for_the_same_arc_into_a_wall_is_not_held_against_it() -> None:
    """50 ticks of the same command: the robot drives on along the wall at 1 m/s and its disc
    never reaches the wall (slowing alone brought it to rest within a second)."""
    gov = governor()
    robot, t = BY_THE_WALL, 0.0
    speeds, ys = [], []
    for _ in range(50):
        obs = hallway(robot, t)
        gov.planner_command(Command(1.0, 0.0), t)
        d = gov.govern(t, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
        robot = RobotState(*first_step(robot, d.command, LIMITS.motion, TICK_S).tolist())
        speeds.append(robot.v_mps)
        ys.append(robot.y_m)
        t = round(t + TICK_S, 6)
    assert min(speeds) > 0.9 and robot.x_m > BY_THE_WALL.x_m + 4.5
    assert min(ys) - RADIUS > WALL_Y
    assert 1 <= gov.failsafe_steers == gov.failsafe_clips


def test_a_command_refused_for_hidden_space_is_slowed_not_steered() -> None:
    """At a door with a room nobody sees into, the refusal is the hidden people's: the gate clips
    the speed as before and does not steer."""
    robot = RobotState(12.0, 0.0, 0.0, 1.5)
    obs = door_observation(robot, door_x_m=14.0, range_m=10.0)
    asked = Command(1.5, 0.0)
    assert not check_motion(obs, asked, LIMITS).admissible
    gov = governor()
    gov.planner_command(asked, 0.0)
    d = gov.govern(0.0, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert d.failsafe_clipped and not d.failsafe_steered and gov.failsafe_steers == 0
    assert d.command.v_mps < asked.v_mps and np.isclose(d.command.omega_radps, 0.0)


def test_teleop_by_the_wall_is_slowed_not_steered() -> None:
    """The operator steers: a teleop command refused for the wall is clipped along its own arc."""
    obs = hallway(BY_THE_WALL)
    gov = governor()
    gov.teleop(Command(1.0, 0.0), 0.0)
    d = gov.govern(0.0, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert d.source is Source.TELEOP and d.failsafe_clipped and not d.failsafe_steered
    assert d.command.omega_radps == 0.0 and d.command.v_mps < 1.0
