"""The governor's fail-safe (safety.law): the planner's test on every command, teleop included.

Scenes are the planner's door hallway (``planner.synthetic.door_observation``: a door in the
left wall into a room nobody can see into). The robot follows each sent command exactly, as the
test's own one-tick rollout says, at 10 Hz. Verdicts are checked with the planner's entry point
``planner.failsafe.check_motion`` (one law for planner and governor).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.failsafe import FailsafeLimits, check_motion, first_step
from planner.state import Command, Observation, RobotState
from planner.synthetic import door_observation
from safety import SafetyGovernor, SafetyLimits, Source

DOOR_X_M = 14.0
TICK_S = 0.1
LIMITS = FailsafeLimits.from_params(PlannerParams(), v_max_mps=3.0, robot_radius_m=0.3)


def governor() -> SafetyGovernor:
    """Acceleration and teleop limits out of the way, so the fail-safe layer acts alone."""
    return SafetyGovernor(SafetyLimits(accel_max_mps2=1e6, ang_accel_max_radps2=1e6, teleop_v_max_mps=3.0))


def door(robot: RobotState, time_s: float = 0.0, door_x_m: float = DOOR_X_M) -> Observation:
    return door_observation(robot, door_x_m=door_x_m, time_s=time_s, range_m=10.0)


def teleop(gov: SafetyGovernor, obs: Observation, command: Command) -> tuple[Command, tuple[str, ...]]:
    gov.teleop(command, obs.time_s)
    d = gov.govern(obs.time_s, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert d.source is Source.TELEOP
    return d.command, d.reasons


#: 2 m before the door at 1.5 m/s (the default teleop cap): 1.25 m/s passes the test, 1.5 does not.
NEAR_DOOR = RobotState(DOOR_X_M - 2.0, 0.0, 0.0, 1.5)


def test_teleop_driving_past_a_door_faster_than_the_failsafe_allows_is_clipped_to_an_admissible_speed() -> None:
    obs = door(NEAR_DOOR)
    asked = Command(1.5, 0.0)
    assert not check_motion(obs, asked, LIMITS).admissible  # the room behind the door is too close
    assert check_motion(obs, Command(1.25, 0.0), LIMITS).admissible
    gov = governor()
    sent, reasons = teleop(gov, obs, asked)
    assert 0.0 <= sent.v_mps < asked.v_mps
    assert check_motion(obs, sent, LIMITS).admissible
    assert any(r.startswith("fail-safe clip") for r in reasons)
    assert gov.failsafe_clips == 1 and gov.admitted_clips == 0
    # The same command far from any unseen space passes untouched.
    far = door(RobotState(2.0, 0.0, 0.0, 1.5), time_s=0.1, door_x_m=40.0)
    assert check_motion(far, asked, LIMITS).admissible
    assert teleop(gov, far, asked)[0] == asked
    assert gov.failsafe_clips == 1


def test_braking_is_never_clipped_even_where_braking_itself_fails_the_test() -> None:
    robot = RobotState(DOOR_X_M - 0.5, 0.0, 0.0, 3.0)  # at full speed, at the door: too late
    obs = door(robot)
    assert not check_motion(obs, Command(0.0, 0.0), LIMITS).admissible
    for braking in (Command(0.0, 0.0), Command(3.0 - 2.0 * TICK_S, 0.0), Command(1.0, 0.3)):
        gov = governor()
        sent, reasons = teleop(gov, obs, braking)
        assert sent == braking
        assert not any(r.startswith("fail-safe") for r in reasons)
        assert gov.failsafe_clips == 0


def test_a_planner_command_the_planner_admitted_and_the_governor_clips_is_counted_apart() -> None:
    gov = governor()
    for k, (admitted, expected) in enumerate(((False, (1, 0)), (True, (2, 1)))):
        obs = door(NEAR_DOOR, time_s=0.1 * k)
        gov.planner_command(Command(1.5, 0.0), obs.time_s)
        d = gov.govern(obs.time_s, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs,
                       admitted=admitted)
        assert d.source is Source.PLANNER and d.failsafe_clipped
        assert (gov.failsafe_clips, gov.admitted_clips) == expected


def test_the_hidden_speed_bound_is_the_larger_of_the_deploy_floor_and_the_planners() -> None:
    obs = door(RobotState(DOOR_X_M - 3.0, 0.0, 0.0, 1.5))
    asked = Command(1.5, 0.0)
    assert check_motion(obs, asked, LIMITS).admissible
    for bound, clipped in ((None, False), (0.5, False), (4.0, True)):
        gov = governor()
        gov.planner_command(asked, 0.0)
        d = gov.govern(0.0, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs,
                       hidden_speed_bound_mps=bound)
        assert d.failsafe_clipped is clipped, bound


def _drive_then_hold(hold_after: int, ticks: int = 40) -> tuple[list[float], list[Source], SafetyGovernor, np.ndarray]:
    """Drive at 2 m/s in an open stretch (the door 40 m off), put the planner on hold after
    ``hold_after`` ticks; the speeds the robot had, the sources, the governor and where it stopped."""
    gov = governor()
    robot, t = RobotState(2.0, 0.0, 0.0, 2.0), 0.0
    speeds, sources = [], []
    for k in range(ticks):
        obs = door(robot, t, door_x_m=40.0)
        if k == hold_after:
            gov.hold("fault: test")
        gov.planner_command(Command(2.0, 0.0), t)
        d = gov.govern(t, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
        speeds.append(robot.v_mps)
        sources.append(d.source)
        robot = RobotState(*first_step(robot, d.command, LIMITS.motion, TICK_S).tolist())
        t = round(t + TICK_S, 6)
    return speeds, sources, gov, robot.position_W


def test_on_a_hold_the_stored_contingency_brings_the_robot_to_rest_along_the_verified_path() -> None:
    speeds, sources, gov, stop_W = _drive_then_hold(hold_after=5)
    assert sources[:5] == [Source.PLANNER] * 5 and set(sources[5:]) == {Source.HOLD}
    stored = gov.gate.stored
    assert stored is not None and stored.start_time_s == pytest.approx(0.4)  # the last admitted tick's
    v = np.array(speeds)
    rest = 5 + int(np.argmax(v[5:] < 1e-9))
    # The held ticks brake at the limit (2 m/s^2), not a hard zero: 2.0 -> 1.8 -> ... -> 0.
    np.testing.assert_allclose(v[5 : rest + 1], np.maximum(0.0, 2.0 - 0.2 * np.arange(rest - 4)), atol=1e-9)
    assert rest == 5 + 10 and np.all(v[rest:] < 1e-9)
    # At rest where the stored contingency said (its tick, then braking to rest).
    assert np.linalg.norm(stop_W - stored.states[-1, :2]) < 0.05


def test_the_estop_is_a_hard_zero_whatever_is_stored() -> None:
    gov = governor()
    obs = door(RobotState(2.0, 0.0, 0.0, 2.0), door_x_m=40.0)
    gov.planner_command(Command(2.0, 0.0), 0.0)
    gov.govern(0.0, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert gov.gate.stored is not None
    gov.estop()
    d = gov.govern(0.1, obs.robot, obs.tracks, obs.robot_radius_m, hold_s=TICK_S, obs=obs)
    assert d.source is Source.ESTOP and d.command == Command.stop()


def test_the_held_contingency_never_drives_faster_than_the_robot_moves() -> None:
    """After an e-stop stopped the robot short of its contingency, a hold sends zeros, not the
    contingency's speed at that time."""
    gov = governor()
    moving = door(RobotState(2.0, 0.0, 0.0, 2.0), door_x_m=40.0)
    gov.planner_command(Command(2.0, 0.0), 0.0)
    gov.govern(0.0, moving.robot, moving.tracks, moving.robot_radius_m, hold_s=TICK_S, obs=moving)
    gov.hold("fault: test")
    at_rest = door(RobotState(2.1, 0.0, 0.0, 0.0), time_s=0.2, door_x_m=40.0)
    d = gov.govern(0.2, at_rest.robot, at_rest.tracks, at_rest.robot_radius_m, hold_s=TICK_S, obs=at_rest)
    assert d.source is Source.HOLD and d.command == Command.stop()
    assert math.isnan(d.failsafe_v_bound_mps)
