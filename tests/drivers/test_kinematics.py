"""Differential-drive kinematics: round trips, signs, curvature-keeping saturation, odometry."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.kinematics import (
    TURN_RAD,
    DiffDriveGeometry,
    MotorSpeeds,
    Odometry,
    command_to_motors,
    motors_to_wheels,
    saturate,
    twist_to_wheels,
    wheels_to_motors,
    wheels_to_twist,
)
from planner.state import Command, RobotState

GEOM = DiffDriveGeometry(
    wheel_radius_m=0.1, track_width_m=0.5, gear_ratio=4.0, left_sign=1, right_sign=-1
)
speeds = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False)


@given(v=speeds, omega=speeds)
def test_twist_round_trips_through_motor_speeds(v: float, omega: float) -> None:
    motors = wheels_to_motors(twist_to_wheels(Command(v, omega), GEOM), GEOM)
    back = wheels_to_twist(motors_to_wheels(motors, GEOM), GEOM)
    assert back.v_mps == pytest.approx(v, abs=1e-9)
    assert back.omega_radps == pytest.approx(omega, abs=1e-9)


def test_straight_ahead_spins_mirrored_motors_opposite_ways() -> None:
    motors = wheels_to_motors(twist_to_wheels(Command(1.0, 0.0), GEOM), GEOM)
    # 1 m/s on a 0.1 m wheel = 1/(2 pi 0.1) wheel turn/s, times 4 motor turns per wheel turn
    expected = 4.0 / (TURN_RAD * 0.1)
    assert motors.left_turns_s == pytest.approx(expected)
    assert motors.right_turns_s == pytest.approx(-expected)


def test_turning_left_in_place_drives_right_wheel_forward() -> None:
    wheels = twist_to_wheels(Command(0.0, 1.0), GEOM)
    assert wheels.right_radps == pytest.approx(0.25 / 0.1)
    assert wheels.left_radps == pytest.approx(-0.25 / 0.1)


@given(left=speeds, right=speeds, limit=st.floats(min_value=0.1, max_value=3.0))
def test_saturation_respects_limit_and_keeps_curvature(
    left: float, right: float, limit: float
) -> None:
    out = saturate(MotorSpeeds(left, right), limit)
    assert abs(out.left_turns_s) <= limit + 1e-12
    assert abs(out.right_turns_s) <= limit + 1e-12
    # same direction and ratio: the wheel-speed vector is only scaled down
    assert out.left_turns_s * right == pytest.approx(out.right_turns_s * left, abs=1e-9)
    assert out.left_turns_s * left >= 0.0 and out.right_turns_s * right >= 0.0
    if max(abs(left), abs(right)) <= limit:
        assert out == MotorSpeeds(left, right)


def test_saturated_command_keeps_its_curvature() -> None:
    cmd = Command(3.0, 2.0)  # far above the wheel-speed limit
    geom = DiffDriveGeometry(max_motor_turns_s=2.0)
    motors = command_to_motors(cmd, geom)
    assert max(abs(motors.left_turns_s), abs(motors.right_turns_s)) == pytest.approx(2.0)
    twist = wheels_to_twist(motors_to_wheels(motors, geom), geom)
    assert twist.omega_radps / twist.v_mps == pytest.approx(cmd.omega_radps / cmd.v_mps)
    assert twist.v_mps < cmd.v_mps


def test_non_finite_wheel_speeds_saturate_to_stop() -> None:
    assert saturate(MotorSpeeds(math.nan, 1.0), 1.0) == MotorSpeeds(0.0, 0.0)


def test_geometry_is_validated() -> None:
    with pytest.raises(ValueError):
        DiffDriveGeometry(wheel_radius_m=0.0)
    with pytest.raises(ValueError):
        DiffDriveGeometry(left_sign=0)


def _drive(
    odom: Odometry, cmd: Command, seconds: float, steps: int, start: tuple[float, float]
) -> tuple[float, float]:
    """Feed odometry the motor positions of a constant twist; returns the end positions."""
    motors = wheels_to_motors(twist_to_wheels(cmd, GEOM), GEOM)
    left, right = start
    for _ in range(steps):
        left += motors.left_turns_s * seconds / steps
        right += motors.right_turns_s * seconds / steps
        odom.update(left, right)
    return left, right


def test_odometry_straight_line() -> None:
    odom = Odometry(GEOM)
    odom.update(10.0, -3.0)  # anchors only: the drives' positions need not start at zero
    _drive(odom, Command(1.0, 0.0), 2.0, 20, (10.0, -3.0))
    assert (odom.x_m, odom.y_m, odom.theta_rad) == pytest.approx((2.0, 0.0, 0.0), abs=1e-9)


def test_odometry_follows_a_circle_exactly() -> None:
    odom = Odometry(GEOM)
    odom.update(0.0, 0.0)
    # radius 1 m, quarter circle: v = 1 m/s, omega = 1 rad/s for pi/2 s, in 3 coarse steps
    _drive(odom, Command(1.0, 1.0), math.pi / 2, 3, (0.0, 0.0))
    assert odom.x_m == pytest.approx(1.0, abs=1e-9)
    assert odom.y_m == pytest.approx(1.0, abs=1e-9)
    assert odom.theta_rad == pytest.approx(math.pi / 2, abs=1e-9)


def test_odometry_pose_maps_into_the_start_frame() -> None:
    odom = Odometry(GEOM)
    odom.update(0.0, 0.0)
    _drive(odom, Command(1.0, 0.0), 1.0, 5, (0.0, 0.0))
    pose = odom.pose_in(RobotState(2.0, 1.0, math.pi / 2), Command(1.0, 0.0))
    assert (pose.x_m, pose.y_m, pose.theta_rad) == pytest.approx((2.0, 2.0, math.pi / 2), abs=1e-9)
    assert pose.v_mps == 1.0


@given(
    v=st.floats(min_value=-2.0, max_value=2.0),
    omega=st.floats(min_value=-2.0, max_value=2.0),
    seconds=st.floats(min_value=0.1, max_value=3.0),
    steps=st.integers(min_value=1, max_value=30),
)
def test_odometry_matches_the_closed_form_unicycle(
    v: float, omega: float, seconds: float, steps: int
) -> None:
    odom = Odometry(GEOM)
    odom.update(0.0, 0.0)
    _drive(odom, Command(v, omega), seconds, steps, (0.0, 0.0))
    theta = omega * seconds
    if abs(omega) < 1e-6:
        x, y = v * seconds, 0.0
    else:
        x, y = v / omega * math.sin(theta), v / omega * (1.0 - math.cos(theta))
    assert odom.x_m == pytest.approx(x, abs=1e-6)
    assert odom.y_m == pytest.approx(y, abs=1e-6)
    assert math.cos(odom.theta_rad) == pytest.approx(math.cos(theta), abs=1e-9)
    assert math.sin(odom.theta_rad) == pytest.approx(math.sin(theta), abs=1e-9)
