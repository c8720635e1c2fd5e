"""Social-force crowd behaviour: lanes, hard constraints, reactions to the robot, density."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sim import forces, sight
from sim.crowd import Crowd, CrowdParams
from sim.populate import build_crowd
from sim.scenarios import make_scenario
from sim.world import Area, Box, Hallway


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


def _worst_gap_m(crowd: Crowd) -> float:
    """The smallest gap between two active humans' bodies [m] (negative: overlap)."""
    p = crowd.positions_W[crowd.active]
    r = crowd.radii_m[crowd.active]
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    np.fill_diagonal(d, np.inf)
    return float((d - r[:, None] - r[None, :]).min())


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
@example(seed=56, speed=0.5)
def test_nobody_walks_through_anyone_or_the_walls(seed: int, speed: float) -> None:
    # ``_two_way`` draws its start without clearance (seed 56: 9 pairs overlap, by up to
    # 0.27 m), which one step's projection passes shrink but need not clear; the scenarios
    # never start that way (sim.populate keeps clearance). So the first step must shrink the
    # worst overlap, and from the second step on nobody may overlap anyone.
    crowd = _two_way(30, seed=seed, length=12.0, speed=speed)
    h = crowd.hallway.half_width_m
    robot = np.array([6.0, 0.0])
    start_gap_m = _worst_gap_m(crowd)
    for step in range(200):
        crowd.step(0.05, robot, np.zeros(2), 0.3)
        act = crowd.active
        p = crowd.positions_W[act]
        r = crowd.radii_m[act]
        gap_m = _worst_gap_m(crowd)
        if step == 0:
            assert gap_m > -0.02 or gap_m > 0.5 * start_gap_m
        else:
            assert gap_m > -0.02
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


def _cross_world() -> Hallway:
    return Hallway(30.0, 3.0, areas=(Area(13.5, 1.5, 16.5, 9.5, "corridor"),))


def test_a_routed_walker_follows_its_waypoints_round_a_corner_and_leaves() -> None:
    hall = _cross_world()
    route = np.array([[15.0, 8.0], [15.0, 0.0], [25.0, 0.0]])
    crowd = Crowd(hall, route[:1], np.array([1.0]), np.array([1.2]), np.array([0.0]), np.array([0.25]),
                  np.random.default_rng(0), routes=[route])
    ys, xs = [], []
    for _ in range(400):
        crowd.step(0.05)
        if crowd.active[0]:
            xs.append(crowd.positions_W[0, 0])
            ys.append(crowd.positions_W[0, 1])
    assert min(ys) < 0.5 and max(xs) > 24.0  # went down the corridor, then along the hallway
    assert not crowd.active[0]  # left at the route's end, never re-entered


def test_a_walker_departs_at_its_time_and_not_before() -> None:
    hall = _cross_world()
    route = np.array([[15.0, 8.0], [15.0, -1.0]])
    crowd = Crowd(hall, route[:1], np.array([1.0]), np.array([1.0]), np.array([0.0]), np.array([0.25]),
                  np.random.default_rng(0), routes=[route], depart_s=np.array([1.0]))
    for _ in range(19):
        crowd.step(0.05)
        assert not crowd.active[0]
    crowd.step(0.05)
    crowd.step(0.05)
    assert crowd.active[0]


def test_a_hidden_walker_does_not_react_to_the_robot_until_it_can_see_it() -> None:
    """Behind the corner the robot's force on them is zero; in sight it is not."""
    hall = _cross_world()
    route = np.array([[15.0, 8.0], [15.0, -5.0]])
    params = CrowdParams(robot_by_sight=True)
    crowd = Crowd(hall, route[:1], np.array([1.0]), np.array([1.0]), np.array([0.0]), np.array([0.25]),
                  np.random.default_rng(0), params=params, routes=[route])
    robot = np.array([12.0, 0.3])
    crowd.step(0.05, robot, np.zeros(2))
    assert not crowd.aware[0] and np.allclose(crowd.robot_accel_W[0], 0.0)
    for _ in range(200):
        crowd.step(0.05, robot, np.zeros(2))
        if crowd.aware[0]:
            break
    assert crowd.aware[0] and crowd.positions_W[0, 1] < 3.5  # noticed only near the corridor mouth
    crowd.step(0.05, robot, np.zeros(2))
    assert np.linalg.norm(crowd.robot_accel_W[0]) > 0.0
    always = Crowd(hall, route[:1], np.array([1.0]), np.array([1.0]), np.array([0.0]), np.array([0.25]),
                   np.random.default_rng(0), routes=[route])
    always.step(0.05, robot, np.zeros(2))
    assert always.aware[0] and np.linalg.norm(always.robot_accel_W[0]) > 0.0


def test_a_person_behind_another_does_not_see_the_robot() -> None:
    hall = Hallway(30.0, 3.0)
    pos = np.array([[10.0, 0.0], [8.0, 0.0]])
    heading = np.array([[-1.0, 0.0], [-1.0, 0.0]])
    seen = sight.sees_robot(hall, pos, heading, np.full(2, 0.25), np.ones(2, bool), np.array([5.0, 0.0]),
                            np.deg2rad(100.0), 15.0)
    assert list(seen) == [False, True]
    behind = sight.sees_robot(hall, pos[1:], -heading[1:], np.full(1, 0.25), np.ones(1, bool),
                              np.array([5.0, 0.0]), np.deg2rad(100.0), 15.0)
    assert not behind[0]  # the robot is behind them, outside their field of view


def test_the_random_crowd_of_the_new_scenes_walks_in_groups_abreast_with_a_speed_spread() -> None:
    sc = make_scenario("crossing", seed=4, density=4.0)
    hall = Hallway(sc.length_m, sc.width_m, sc.obstacles, sc.areas, sc.open_ends)
    crowd = build_crowd(sc, hall, np.random.default_rng(sc.seed))
    n_placed = len(sc.placed)
    x = crowd.positions_W[n_placed:, 0]
    v = crowd.desired_speeds_mps[n_placed:]
    pairs = [(i, j) for i in range(len(x)) for j in range(i + 1, len(x)) if x[i] == x[j]]
    assert pairs, "no group was drawn"
    assert all(v[i] == v[j] for i, j in pairs)
    assert len(set(np.round(v, 6))) > 2  # speeds spread between groups
    i, j = (n_placed + k for k in pairs[0])
    for _ in range(60):
        crowd.step(0.05)
    if crowd.active[i] and crowd.active[j] and crowd.ids[i] == i and crowd.ids[j] == j:
        assert abs(crowd.positions_W[i, 0] - crowd.positions_W[j, 0]) < 0.6  # still abreast after 3 s
    old = make_scenario("hallway-25", seed=4, density=4.0)
    old_crowd = build_crowd(old, Hallway(old.length_m, old.width_m), np.random.default_rng(4))
    assert len(set(old_crowd.desired_speeds_mps)) == 1  # the paper's trials keep one speed


def test_the_general_wall_force_pushes_away_from_the_nearest_wall() -> None:
    hall = _cross_world()
    acc = forces.wall_field_accel(hall, np.array([[5.0, 1.1], [14.0, 5.0]]), np.full(2, 0.25), 5.0, 0.15)
    assert acc[0, 1] < 0 and abs(acc[0, 0]) < 1e-9
    assert acc[1, 0] > 0 and abs(acc[1, 1]) < 1e-9
