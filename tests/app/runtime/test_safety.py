"""The safety governor, layer by layer: arbitration, timeouts, limits, e-stop, separation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.state import Command, HumanTrack, RobotState
from safety import SafetyGovernor, SafetyLimits, Source, separation_bound

ROBOT = RobotState(0.0, 0.0, 0.0)


def human(x: float, y: float = 0.0, radius: float = 0.25) -> HumanTrack:
    pos = np.array([x, y])
    return HumanTrack(1, pos, np.zeros(2), pos[None, :], 0.1, radius)


def fast_governor(**kw: float) -> SafetyGovernor:
    """Generous acceleration limits so single layers can be tested on their own."""
    return SafetyGovernor(SafetyLimits(accel_max_mps2=1e6, ang_accel_max_radps2=1e6, **kw))


def test_planner_command_passes_when_nothing_restricts_it() -> None:
    gov = fast_governor()
    gov.planner_command(Command(1.0, 0.2), 0.0)
    d = gov.govern(0.0, ROBOT)
    assert d.source is Source.PLANNER
    assert d.command == Command(1.0, 0.2)
    assert d.reasons == ()


def test_teleop_beats_planner_and_estop_beats_both() -> None:
    gov = fast_governor()
    gov.planner_command(Command(2.0, 0.0), 0.0)
    gov.teleop(Command(0.5, 0.1), 0.0)
    assert gov.govern(0.0, ROBOT).source is Source.TELEOP
    gov.estop()
    d = gov.govern(0.01, ROBOT)
    assert d.source is Source.ESTOP and d.command == Command.stop()


def test_teleop_mode_ignores_the_planner() -> None:
    gov = fast_governor()
    gov.set_mode("teleop")
    gov.planner_command(Command(2.0, 0.0), 0.0)
    d = gov.govern(0.0, ROBOT)
    assert d.source is Source.TIMEOUT and d.command == Command.stop()


def test_stale_commands_time_out_to_zero() -> None:
    gov = fast_governor(command_timeout_s=0.5, teleop_timeout_s=0.5)
    gov.teleop(Command(1.0, 0.0), 0.0)
    assert gov.govern(0.49, ROBOT).command.v_mps == pytest.approx(1.0)
    d = gov.govern(0.51, ROBOT)
    assert d.source is Source.TIMEOUT and d.command == Command.stop()
    gov.planner_command(Command(1.0, 0.0), 1.0)
    assert gov.govern(1.4, ROBOT).source is Source.PLANNER
    assert gov.govern(1.6, ROBOT).command == Command.stop()


def test_teleop_silence_is_zero_by_the_timeout_whatever_the_tick_phase() -> None:
    """A command sent at a tick is in force until the next: no non-zero teleop command may
    still be in force after ``teleop_timeout_s`` of silence (0.5 s), at any tick phase."""
    period = 0.1
    for phase in (0.0, 0.01, 0.03, 0.05, 0.07, 0.099):
        gov = fast_governor(teleop_timeout_s=0.5)
        gov.set_mode("teleop")
        gov.teleop(Command(0.8, 0.0), 0.0)  # the last command before silence
        tick_times = [phase + k * period for k in range(10)]
        sent = [gov.govern(t, ROBOT, hold_s=period).command.v_mps for t in tick_times]
        moving = [t for t, v in zip(tick_times, sent, strict=True) if v != 0.0]
        first_zero = next(t for t, v in zip(tick_times, sent, strict=True) if v == 0.0)
        assert moving, phase  # it drove until the last tick that keeps the promise ...
        assert moving[-1] + period <= 0.5 + 1e-9, (phase, moving[-1])
        assert first_zero <= 0.5 + 1e-9, (phase, first_zero)  # ... and zero goes out by 0.5 s
        assert first_zero == pytest.approx(moving[-1] + period)


def test_non_finite_command_becomes_stop() -> None:
    gov = fast_governor()
    gov.planner_command(Command(math.nan, 0.0), 0.0)
    d = gov.govern(0.0, ROBOT)
    assert d.command == Command.stop() and "non-finite" in d.reasons[0]


def test_velocity_limits_clip_planner_and_teleop() -> None:
    gov = fast_governor(v_max_mps=2.0, omega_max_radps=1.0, teleop_v_max_mps=0.8)
    gov.planner_command(Command(5.0, -3.0), 0.0)
    d = gov.govern(0.0, ROBOT)
    assert d.command == Command(2.0, -1.0) and "velocity limit" in d.reasons
    gov.teleop(Command(-3.0, 0.0), 0.1)
    assert gov.govern(0.1, ROBOT).command.v_mps == pytest.approx(-0.8)


def test_acceleration_limit_ramps_up_but_never_delays_slowing_down() -> None:
    gov = SafetyGovernor(SafetyLimits(accel_max_mps2=2.0, ang_accel_max_radps2=4.0))
    gov.planner_command(Command(0.0, 0.0), 0.0)
    gov.govern(0.0, ROBOT)
    gov.planner_command(Command(3.0, 1.0), 0.1)
    d = gov.govern(0.1, ROBOT)
    assert d.command.v_mps == pytest.approx(0.2)
    assert d.command.omega_radps == pytest.approx(0.4)
    assert "acceleration limit" in d.reasons
    gov.planner_command(Command(0.0, 0.0), 0.2)
    assert gov.govern(0.2, ROBOT).command == Command(0.0, 0.0)


def test_estop_latches_until_reset_and_nothing_restarts_by_itself() -> None:
    gov = fast_governor()
    gov.estop("test")
    for t in (0.0, 0.1, 5.0):
        gov.planner_command(Command(1.0, 0.0), t)
        assert gov.govern(t, ROBOT).source is Source.ESTOP
    assert gov.reset_estop() is True
    gov.planner_command(Command(1.0, 0.0), 6.0)
    d = gov.govern(6.0, ROBOT)
    assert d.command == Command.stop() and "on hold" in d.reasons[0]
    gov.resume()
    gov.planner_command(Command(1.0, 0.0), 6.1)
    assert gov.govern(6.1, ROBOT).command.v_mps == pytest.approx(1.0)


def test_a_fault_puts_the_planner_on_hold_until_resume() -> None:
    gov = fast_governor()
    gov.planner_command(Command(1.0, 0.0), 0.0)
    assert gov.govern(0.0, ROBOT).source is Source.PLANNER
    d = gov.govern(0.1, ROBOT, faults=("left node 0: no heartbeat",))
    assert d.source is Source.FAULT and gov.on_hold
    assert gov.hold_reason == "fault: left node 0: no heartbeat"
    for t in (0.2, 0.3, 5.0):  # the fault is gone; fresh planner commands keep coming
        gov.planner_command(Command(1.0, 0.0), t)
        d = gov.govern(t, ROBOT)
        assert d.command == Command.stop() and "resume" in d.reasons[0]
    gov.resume()
    gov.planner_command(Command(1.0, 0.0), 5.1)
    assert gov.govern(5.1, ROBOT).command.v_mps == pytest.approx(1.0)


def test_any_reset_puts_the_planner_on_hold() -> None:
    gov = fast_governor()
    assert gov.reset_estop() is False  # nothing was latched: still a reset
    gov.planner_command(Command(1.0, 0.0), 0.0)
    assert gov.govern(0.0, ROBOT).command == Command.stop() and gov.on_hold
    gov.set_mode("auto")
    gov.planner_command(Command(1.0, 0.0), 0.1)
    assert gov.govern(0.1, ROBOT).source is Source.PLANNER


def test_drive_fault_zeroes_velocity_and_names_the_fault() -> None:
    gov = fast_governor()
    gov.teleop(Command(1.0, 0.0), 0.0)
    d = gov.govern(0.0, ROBOT, faults=("axis 0 error",))
    assert d.source is Source.FAULT and d.command == Command.stop()
    assert "axis 0 error" in d.reasons[0]


def test_separation_clamp_bounds_closing_speed() -> None:
    gov = fast_governor(separation_gain_per_s=1.0, separation_min_m=0.2)
    # human centre 1.55 m ahead: surface distance 1.55 - 0.25 - 0.3 = 1.0 m
    gov.planner_command(Command(3.0, 0.0), 0.0)
    d = gov.govern(0.0, ROBOT, (human(1.55),), robot_radius_m=0.3)
    assert d.command.v_mps == pytest.approx(0.8)
    assert d.nearest_human_m == pytest.approx(1.0)
    assert any("separation" in r for r in d.reasons)


def test_separation_clamp_stops_at_d_min_but_lets_the_robot_back_away() -> None:
    gov = fast_governor(separation_gain_per_s=1.0, separation_min_m=0.2)
    close = (human(0.7),)  # surface distance 0.15 m < d_min
    gov.planner_command(Command(1.0, 0.0), 0.0)
    assert gov.govern(0.0, ROBOT, close).command.v_mps == pytest.approx(0.0)
    gov.planner_command(Command(-0.5, 0.0), 0.1)
    assert gov.govern(0.1, ROBOT, close).command.v_mps == pytest.approx(-0.5)


def test_human_beside_the_robot_does_not_block_forward_motion() -> None:
    gov = fast_governor(separation_gain_per_s=1.0, separation_min_m=0.2)
    gov.planner_command(Command(2.0, 0.0), 0.0)
    assert gov.govern(0.0, ROBOT, (human(0.0, 1.2),)).command.v_mps == pytest.approx(2.0)


def test_separation_bound_is_monotone_in_distance() -> None:
    bounds = [
        separation_bound(ROBOT, 0.3, (human(x),), 1.0, 1.5, 0.15)[0] for x in np.linspace(0.6, 6, 20)
    ]
    assert all(b2 >= b1 for b1, b2 in zip(bounds, bounds[1:], strict=False))


def test_limits_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="v_max_mps"):
        SafetyLimits(v_max_mps=math.inf)
