"""Social-force crowd behaviour: lanes, hard constraints, reactions to the robot, density."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.crowd import Crowd
from sim.world import Box, Hallway


def _two_way(n: int, seed: int, length: float = 30.0, speed: float = 1.2) -> Crowd:
    """``n`` humans at uniform random y (no lane bias at the start), half walking each way."""
    hall = Hallway(length, 3.0)
    rng = np.random.default_rng(seed)
    xs = np.linspace(1.0, length - 1.0, n) + rng.uniform(-0.2, 0.2, n)
    ys = rng.uniform(-1.2, 1.2, n)
    dirs = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    return Crowd(
        hall,
        positions_W=np.column_stack([xs, ys]),
        directions=dirs,
        desired_speeds_mps=np.full(n, speed),
        lane_y_m=-dirs * 0.75,
        radii_m=np.full(n, 0.25),
        rng=rng,
    )


def test_lanes_form_in_two_way_traffic() -> None:
    crowd = _two_way(24, seed=3)
    before = np.mean(np.sign(crowd.positions_W[:, 1]) == -np.sign(crowd.directions))
    for _ in range(400):
        crowd.step(0.05)
    act = crowd.active
    on_right = np.sign(crowd.positions_W[act, 1]) == -np.sign(crowd.directions[act])
    assert before < 0.7
    assert on_right.mean() > 0.9
    # The two streams are separated: +x walkers below, -x walkers above.
    y_pos = crowd.positions_W[act & (crowd.directions > 0), 1].mean()
    y_neg = crowd.positions_W[act & (crowd.directions < 0), 1].mean()
    assert y_pos < -0.3 < 0.3 < y_neg


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), speed=st.floats(0.5, 3.5))
def test_nobody_walks_through_anyone_or_the_walls(seed: int, speed: float) -> None:
    crowd = _two_way(30, seed=seed, length=12.0, speed=speed)
    h = crowd.hallway.half_width_m
    robot = np.array([6.0, 0.0])
    for _ in range(200):
        crowd.step(0.05, robot, np.zeros(2), 0.3)
        act = crowd.active
        p = crowd.positions_W[act]
        r = crowd.radii_m[act]
        d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
        np.fill_diagonal(d, np.inf)
        assert (d - r[:, None] - r[None, :]).min() > -0.02
        assert np.all(np.abs(p[:, 1]) <= h - r + 1e-9)
        assert (np.hypot(*(p - robot).T) - r - 0.3).min() > -0.02


def test_standing_humans_stay_near_their_spot_and_step_aside_for_the_robot() -> None:
    hall = Hallway(10.0, 3.0)
    crowd = Crowd(hall, np.array([[5.0, -0.75], [6.0, -0.5]]), np.array([1.0, -1.0]), np.zeros(2), np.array([-0.75, 0.75]), np.full(2, 0.25), np.random.default_rng(0))
    for _ in range(400):
        crowd.step(0.05)
    assert np.all(np.hypot(*(crowd.positions_W - [[5.0, -0.75], [6.0, -0.5]]).T) < 0.15)
    assert np.all(np.hypot(*crowd.velocities_W.T) < 0.01)
    # A robot pressing against one pushes them aside; they do not walk off.
    for _ in range(40):
        crowd.step(0.05, np.array([5.0, -0.25]), np.zeros(2), 0.3)
    assert crowd.positions_W[0, 1] < -0.8
    assert abs(crowd.positions_W[0, 0] - 5.0) < 0.3


def test_a_robot_in_the_way_makes_a_walker_steer_and_counts_only_the_robot() -> None:
    hall = Hallway(20.0, 3.0)
    args = (np.array([[2.0, -0.75]]), np.array([1.0]), np.array([1.2]), np.array([-0.75]), np.array([0.25]))
    free = Crowd(hall, *args, rng=np.random.default_rng(0))
    blocked = Crowd(hall, *args, rng=np.random.default_rng(0))
    robot = np.array([4.5, -0.75])
    for _ in range(60):
        free.step(0.05)
        blocked.step(0.05, robot, np.zeros(2), 0.3)
    assert abs(free.positions_W[0, 1] + 0.75) < 0.15
    assert np.hypot(*(blocked.positions_W[0] - free.positions_W[0])) > 0.3
    assert np.hypot(*blocked.robot_deviation_W[0]) > 0.1
    assert np.allclose(free.robot_deviation_W, 0.0)


def test_humans_leave_at_their_exit_and_re_enter_to_hold_the_density() -> None:
    crowd = _two_way(10, seed=1, length=10.0, speed=2.0)
    first_ids = set(crowd.ids.tolist())
    for _ in range(300):
        crowd.step(0.05)
    assert crowd.active.sum() >= 8
    assert set(crowd.ids.tolist()) - first_ids, "no human re-entered"
    assert np.all(crowd.positions_W[crowd.active, 0] >= -0.01)
    assert np.all(crowd.positions_W[crowd.active, 0] <= 10.01)


def test_humans_walk_around_a_static_box_and_never_enter_it() -> None:
    box = Box(5.0, -1.5, 6.0, -0.3)
    hall = Hallway(12.0, 3.0, (box,))
    n = 6
    crowd = Crowd(
        hall,
        positions_W=np.column_stack([np.linspace(1.0, 3.5, n), np.tile([-0.9, -0.4], n // 2)]),
        directions=np.ones(n),
        desired_speeds_mps=np.full(n, 1.5),
        lane_y_m=np.full(n, -0.75),
        radii_m=np.full(n, 0.25),
        rng=np.random.default_rng(0),
        respawn=False,
    )
    for _ in range(200):
        crowd.step(0.05)
        assert hall.box_clearance(crowd.positions_W).min() >= 0.25 - 0.02
    assert np.all(crowd.positions_W[:, 0] > 6.5), "someone is stuck in front of the box"


def _line(xs: list[float], speeds: list[float]) -> Crowd:
    """Humans in the right-hand lane, all walking +x."""
    n = len(xs)
    return Crowd(
        Hallway(30.0, 3.0),
        positions_W=np.column_stack([xs, np.full(n, -0.75)]),
        directions=np.ones(n),
        desired_speeds_mps=np.array(speeds),
        lane_y_m=np.full(n, -0.75),
        radii_m=np.full(n, 0.25),
        rng=np.random.default_rng(0),
        respawn=False,
    )


def test_a_faster_walker_overtakes_a_slower_one_on_the_left_and_merges_back() -> None:
    crowd = _line([2.0, 5.0], [1.5, 0.5])
    max_y = -np.inf
    for _ in range(300):
        crowd.step(0.05)
        p = crowd.positions_W
        assert np.hypot(*(p[0] - p[1])) > 0.5 - 0.02
        max_y = max(max_y, p[0, 1])
    assert crowd.positions_W[0, 0] > crowd.positions_W[1, 0] + 2.0
    assert max_y > -0.2  # went round on the left (+y for +x walkers)
    assert abs(crowd.positions_W[0, 1] + 0.75) < 0.2  # and back in lane


def test_walkers_go_round_a_standing_robot_and_it_counts_as_the_robots_doing() -> None:
    crowd = _line([1.0], [1.2])
    robot = np.array([5.0, -0.75])
    peak = 0.0
    for _ in range(200):
        crowd.step(0.05, robot, np.zeros(2), 0.3)
        assert np.hypot(*(crowd.positions_W[0] - robot)) > 0.55 - 0.02
        peak = max(peak, float(np.hypot(*crowd.robot_deviation_W[0])))
    assert crowd.positions_W[0, 0] > 7.0
    assert peak > 0.15
