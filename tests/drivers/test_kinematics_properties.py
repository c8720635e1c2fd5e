"""Property tests of the diff-drive kinematics over arbitrary geometries (hypothesis).

The fixed-geometry cases live in ``test_kinematics.py``; here every property
must hold for any wheel radius, track width, gear ratio and motor mounting:
round trips, a speed limit that is never exceeded and keeps the commanded
curvature, and odometry whose pose does not depend on how often it is read.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.kinematics import (
    TURN_RAD,
    DiffDriveGeometry,
    Odometry,
    command_to_motors,
    motors_to_wheels,
    twist_to_wheels,
    wheels_to_motors,
    wheels_to_twist,
)
from planner.state import Command

geometries = st.builds(
    DiffDriveGeometry,
    wheel_radius_m=st.floats(0.02, 0.5),
    track_width_m=st.floats(0.1, 1.5),
    gear_ratio=st.floats(0.5, 50.0),
    left_sign=st.sampled_from([-1, 1]),
    right_sign=st.sampled_from([-1, 1]),
    max_motor_turns_s=st.floats(0.5, 100.0),
)
speeds = st.floats(-5.0, 5.0, allow_nan=False)


@given(geom=geometries, v=speeds, omega=speeds)
def test_twist_round_trips_for_any_geometry(geom: DiffDriveGeometry, v: float, omega: float) -> None:
    back = wheels_to_twist(motors_to_wheels(wheels_to_motors(twist_to_wheels(Command(v, omega), geom),
                                                             geom), geom), geom)
    assert back.v_mps == pytest.approx(v, abs=1e-9)
    assert back.omega_radps == pytest.approx(omega, abs=1e-9)


@given(geom=geometries, v=speeds, omega=speeds)
def test_limited_command_never_exceeds_the_limit_and_keeps_the_path(
    geom: DiffDriveGeometry, v: float, omega: float
) -> None:
    motors = command_to_motors(Command(v, omega), geom)
    limit = geom.max_motor_turns_s
    assert abs(motors.left_turns_s) <= limit * (1 + 1e-12)
    assert abs(motors.right_turns_s) <= limit * (1 + 1e-12)
    got = wheels_to_twist(motors_to_wheels(motors, geom), geom)
    # One common scale factor in [0, 1]: same direction, same curvature, never faster.
    scale = math.hypot(got.v_mps, got.omega_radps) / max(math.hypot(v, omega), 1e-300)
    assert scale <= 1.0 + 1e-9
    assert got.v_mps == pytest.approx(scale * v, abs=1e-9)
    assert got.omega_radps == pytest.approx(scale * omega, abs=1e-9)


def _drive(odo: Odometry, geom: DiffDriveGeometry, d_left_m: float, d_right_m: float,
           pieces: int, start: tuple[float, float]) -> tuple[float, float]:
    """Feed ``pieces`` equal increments of wheel travel [m]; returns the final motor positions."""
    k = geom.gear_ratio / (TURN_RAD * geom.wheel_radius_m)  # motor turns per metre of wheel travel
    left, right = start
    for _ in range(pieces):
        left += geom.left_sign * k * d_left_m / pieces
        right += geom.right_sign * k * d_right_m / pieces
        odo.update(left, right)
    return left, right


@settings(max_examples=60, deadline=None)
@given(geom=geometries, d_left=st.floats(-3.0, 3.0), d_right=st.floats(-3.0, 3.0),
       pieces=st.integers(1, 40))
def test_odometry_of_one_arc_does_not_depend_on_the_read_rate(
    geom: DiffDriveGeometry, d_left: float, d_right: float, pieces: int
) -> None:
    coarse, fine = Odometry(geom), Odometry(geom)
    for odo in (coarse, fine):
        odo.update(0.0, 0.0)
    _drive(coarse, geom, d_left, d_right, 1, (0.0, 0.0))
    _drive(fine, geom, d_left, d_right, pieces, (0.0, 0.0))
    assert fine.x_m == pytest.approx(coarse.x_m, abs=1e-7)
    assert fine.y_m == pytest.approx(coarse.y_m, abs=1e-7)
    assert math.remainder(fine.theta_rad - coarse.theta_rad, TURN_RAD) == pytest.approx(0.0, abs=1e-9)
    # An arc's chord is never longer than the path.
    assert math.hypot(coarse.x_m, coarse.y_m) <= 0.5 * abs(d_left + d_right) + 1e-9


@settings(max_examples=60, deadline=None)
@given(geom=geometries, d_left=st.floats(-3.0, 3.0), d_right=st.floats(-3.0, 3.0))
def test_driving_an_arc_back_returns_to_the_start(
    geom: DiffDriveGeometry, d_left: float, d_right: float
) -> None:
    odo = Odometry(geom)
    odo.update(0.0, 0.0)
    end = _drive(odo, geom, d_left, d_right, 3, (0.0, 0.0))
    _drive(odo, geom, -d_left, -d_right, 5, end)
    assert odo.x_m == pytest.approx(0.0, abs=1e-7) and odo.y_m == pytest.approx(0.0, abs=1e-7)
    assert math.remainder(odo.theta_rad, TURN_RAD) == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(geom=geometries, d_left=st.floats(-3.0, 3.0), d_right=st.floats(-3.0, 3.0))
def test_swapping_the_wheels_mirrors_the_path(
    geom: DiffDriveGeometry, d_left: float, d_right: float
) -> None:
    a, b = Odometry(geom), Odometry(geom)
    for odo in (a, b):
        odo.update(0.0, 0.0)
    _drive(a, geom, d_left, d_right, 4, (0.0, 0.0))
    _drive(b, geom, d_right, d_left, 4, (0.0, 0.0))
    assert b.x_m == pytest.approx(a.x_m, abs=1e-7)
    assert b.y_m == pytest.approx(-a.y_m, abs=1e-7)
    assert math.remainder(b.theta_rad + a.theta_rad, TURN_RAD) == pytest.approx(0.0, abs=1e-9)


@given(geom=geometries, left=st.floats(-1e6, 1e6), right=st.floats(-1e6, 1e6))
def test_non_finite_readings_never_move_the_pose(geom: DiffDriveGeometry, left: float,
                                                 right: float) -> None:
    odo = Odometry(geom)
    odo.update(left, right)
    for bad in (math.nan, math.inf, -math.inf):
        odo.update(bad, right)
        odo.update(left, bad)
    assert (odo.x_m, odo.y_m, odo.theta_rad) == (0.0, 0.0, 0.0)
    odo.update(left, right)  # the anchor survived the bad readings
    assert (odo.x_m, odo.y_m, odo.theta_rad) == (0.0, 0.0, 0.0)
