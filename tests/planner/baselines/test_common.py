"""Shared baseline helpers: wall distances, time to collision, route carrot, labels."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.baselines.common import (
    RouteLine,
    UnicycleLimits,
    WallField,
    label_maneuver,
    limit_twist,
    time_to_collision,
    track_velocity,
)
from planner.state import HumanTrack, Maneuver, RobotState
from tests.scenes import Hallway, Walker


def _track(x: float, y: float, vx: float, vy: float = 0.0) -> HumanTrack:
    pos = np.array([x, y])
    return HumanTrack(0, pos, np.array([vx, vy]), pos[None, :], 0.1, 0.25)


@settings(max_examples=40, deadline=None)
@given(x=st.floats(1.0, 24.0), y=st.floats(-1.2, 1.2))
def test_wall_distance_is_distance_to_the_nearer_wall(x: float, y: float) -> None:
    hall = Hallway(resolution_m=0.05)
    walls = WallField(hall.grid, hall.occupied)
    expected = hall.width_m / 2 - abs(y)
    # cell-centre distances: within one cell of the exact value
    assert abs(float(walls.distance(np.array([[x, y]]))[0]) - expected) < 0.08


def test_wall_gradient_points_away_from_the_nearer_wall() -> None:
    hall = Hallway()
    walls = WallField(hall.grid, hall.occupied)
    g = walls.gradient(np.array([[10.0, 1.0], [10.0, -1.1]]))
    assert g[0, 1] < -0.9 and g[1, 1] > 0.9


def test_time_to_collision_head_on_and_diverging() -> None:
    here = np.array([0.0, 0.0])
    oncoming = (_track(10.0, 0.0, -1.0),)
    # closing at 2 m/s, contact at 0.3 + 0.25 m
    assert math.isclose(time_to_collision(here, np.array([1.0, 0.0]), oncoming, 0.3), (10 - 0.55) / 2, rel_tol=1e-6)
    assert time_to_collision(here, np.array([-2.0, 0.0]), oncoming, 0.3) == math.inf
    offset = (_track(10.0, 2.0, -1.0),)
    assert time_to_collision(here, np.array([1.0, 0.0]), offset, 0.3) == math.inf


def test_route_carrot_stays_on_the_start_lane_and_clips_at_the_goal() -> None:
    hall = Hallway()
    route = RouteLine()
    goal = np.array([24.0, -0.75])
    obs = hall.observe(0.0, RobotState(2.0, -0.75, 0.0), goal)
    assert np.allclose(route.carrot(obs, 4.0), [6.0, -0.75])
    # robot drifted to the other lane: the carrot is still on the route
    obs = hall.observe(1.0, RobotState(8.0, 0.8, 0.0), goal)
    assert np.allclose(route.carrot(obs, 4.0), [12.0, -0.75])
    obs = hall.observe(2.0, RobotState(22.0, -0.7, 0.0), goal)
    assert np.allclose(route.carrot(obs, 4.0), goal)


def test_twist_limits_hold() -> None:
    limits = UnicycleLimits(v_max_mps=3.0, omega_max_radps=2.0, accel_mps2=2.0, dt_s=0.1)
    robot = RobotState(0.0, 0.0, 0.0, v_mps=1.0)
    cmd = limit_twist(robot, 5.0, 9.0, limits)
    assert cmd.v_mps == 1.2 and cmd.omega_radps == 2.0
    # a desired velocity straight behind gives no forward speed, a turn
    back = track_velocity(RobotState(0.0, 0.0, 0.0, v_mps=0.0), np.array([-1.0, 0.0]), limits)
    assert back.v_mps == 0.0 and abs(back.omega_radps) == 2.0


def test_labels_cruise_follow_pass() -> None:
    goal = np.array([24.0, -0.75])
    empty = Hallway().observe(0.0, RobotState(2.0, -0.75, 0.0, 2.0), goal)
    assert label_maneuver(empty, None) is Maneuver.CRUISE
    hall = Hallway(walkers=[Walker(4.0, -0.75, 1.0, 0.0)])
    obs = hall.observe(0.0, RobotState(2.0, -0.75, 0.0, 1.0), goal)
    behind = np.array([[2.0, -0.75, 0, 1, 0], [3.0, -0.75, 0, 1, 0]])
    assert label_maneuver(obs, behind, horizon_s=1.0) is Maneuver.FOLLOW
    fast = hall.observe(0.0, RobotState(2.0, -0.75, 0.0, 2.5), goal)
    beside = np.array([[2.0, -0.75, 0, 2.5, 0], [5.5, 0.5, 0, 2.5, 0]])
    assert label_maneuver(fast, beside, horizon_s=1.0) is Maneuver.PASS
