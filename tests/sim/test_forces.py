"""Each social-force term alone: driving, anchors, agents with field of view, walls, obstacles, robot."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import forces
from sim.crowd import Crowd, CrowdParams
from sim.world import Box, Hallway

P = CrowdParams()


def _pairs(
    positions_W: np.ndarray,
    velocities_W: np.ndarray | None = None,
    radii_m: np.ndarray | None = None,
    robot_xy_W: np.ndarray | None = None,
    robot_radius_m: float = 0.3,
) -> forces.Pairs:
    n = len(positions_W)
    radii = np.full(n, 0.25) if radii_m is None else radii_m
    others = radii if robot_xy_W is None else np.append(radii, robot_radius_m)
    reach = radii[:, None] + others[None, :]
    gain = P.agent_strength_mps2 * np.exp(reach / P.agent_range_m)
    vel = np.zeros((n, 2)) if velocities_W is None else velocities_W
    return forces.pair_geometry(positions_W, vel, robot_xy_W, None, gain, reach)


def _agents(pairs: forces.Pairs, headings_W: np.ndarray, fov_lambda: float = P.fov_lambda) -> np.ndarray:
    weights = forces.fov_weights(pairs, headings_W, fov_lambda)
    return forces.agents_accel(*forces.agent_pair_accels(pairs, weights, P.agent_range_m))


# Driving -----------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    v0=st.floats(0.0, 3.5),
    angle=st.floats(-np.pi, np.pi),
    vx=st.floats(-3.0, 3.0),
    vy=st.floats(-3.0, 3.0),
)
def test_driving_points_from_the_velocity_to_the_desired_velocity(v0: float, angle: float, vx: float, vy: float) -> None:
    e = np.array([[np.cos(angle), np.sin(angle)]])
    v = np.array([[vx, vy]])
    accel = forces.driving_accel(np.array([v0]), e, v, P.tau_s)
    np.testing.assert_allclose(accel, (v0 * e - v) / P.tau_s, atol=1e-12)
    # Reached: no more driving.
    assert np.allclose(forces.driving_accel(np.array([v0]), e, v0 * e, P.tau_s), 0.0)


def test_driving_is_faster_for_a_shorter_relaxation_time() -> None:
    e = np.array([[1.0, 0.0]])
    slow = forces.driving_accel(np.array([1.0]), e, np.zeros((1, 2)), 1.0)
    fast = forces.driving_accel(np.array([1.0]), e, np.zeros((1, 2)), 0.25)
    np.testing.assert_allclose(fast, 4.0 * slow)


# Anchors -----------------------------------------------------------------


def test_an_anchor_pulls_a_standing_human_back_and_leaves_walkers_alone() -> None:
    pos = np.array([[5.3, -0.5], [2.0, 0.7]])
    anchors = np.array([[5.0, -0.75], [1.0, 0.0]])
    accel = forces.anchor_accel(pos, anchors, np.array([0.0, 1.2]), P.anchor_gain_per_s2)
    np.testing.assert_allclose(accel[0], -P.anchor_gain_per_s2 * np.array([0.3, 0.25]))
    assert np.all(accel[1] == 0.0)
    # At the spot: no pull.
    assert np.all(forces.anchor_accel(anchors, anchors, np.zeros(2), P.anchor_gain_per_s2) == 0.0)


# Agents and the field of view --------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    x=st.floats(-3.0, 3.0),
    y=st.floats(-3.0, 3.0),
    angle_a=st.floats(-np.pi, np.pi),
    angle_b=st.floats(-np.pi, np.pi),
)
def test_agent_repulsion_is_equal_and_opposite_without_the_field_of_view(x: float, y: float, angle_a: float, angle_b: float) -> None:
    if np.hypot(x, y) < 0.05:
        return
    pairs = _pairs(np.array([[0.0, 0.0], [x, y]]))
    headings_W = np.array([[np.cos(angle_a), np.sin(angle_a)], [np.cos(angle_b), np.sin(angle_b)]])
    accel = _agents(pairs, headings_W, fov_lambda=1.0)
    np.testing.assert_allclose(accel[0], -accel[1], rtol=1e-12, atol=1e-15)
    # Away from the other body.
    assert float(accel[0] @ np.array([x, y])) < 0.0


def test_agent_repulsion_is_symmetric_for_two_humans_facing_each_other() -> None:
    pairs = _pairs(np.array([[0.0, 0.0], [1.0, 0.0]]))
    accel = _agents(pairs, np.array([[1.0, 0.0], [-1.0, 0.0]]))
    np.testing.assert_allclose(accel[0], -accel[1])
    assert accel[0, 0] < 0.0 and accel[0, 1] == 0.0


def test_agent_repulsion_decays_exponentially_with_distance() -> None:
    gaps = np.array([0.0, 0.1, 0.3, 0.6, 1.2, 2.4])
    magnitudes = []
    for gap in gaps:
        pairs = _pairs(np.array([[0.0, 0.0], [0.5 + gap, 0.0]]))
        magnitudes.append(-_agents(pairs, np.array([[1.0, 0.0], [-1.0, 0.0]]))[0, 0])
    m = np.array(magnitudes)
    assert np.all(np.diff(m) < 0.0)
    np.testing.assert_allclose(m[0], P.agent_strength_mps2)  # A at contact, straight ahead
    np.testing.assert_allclose(m, P.agent_strength_mps2 * np.exp(-gaps / P.agent_range_m))


def test_the_field_of_view_weights_ahead_one_beside_half_way_and_behind_lambda() -> None:
    others = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])  # ahead, left, behind
    pairs = _pairs(np.vstack([[[0.0, 0.0]], others]))
    w = forces.fov_weights(pairs, np.tile([1.0, 0.0], (4, 1)), P.fov_lambda)[0, 1:]
    np.testing.assert_allclose(w, [1.0, (1.0 + P.fov_lambda) / 2.0, P.fov_lambda])


def test_the_field_of_view_weakens_a_push_from_behind() -> None:
    ahead = _pairs(np.array([[0.0, 0.0], [0.8, 0.0]]))
    behind = _pairs(np.array([[0.0, 0.0], [-0.8, 0.0]]))
    facing_x = np.tile([1.0, 0.0], (2, 1))
    from_ahead = np.hypot(*_agents(ahead, facing_x)[0])
    from_behind = np.hypot(*_agents(behind, facing_x)[0])
    np.testing.assert_allclose(from_behind, P.fov_lambda * from_ahead)


def test_the_heading_is_the_velocity_when_moving_and_the_desired_direction_when_standing() -> None:
    vel = np.array([[0.0, 2.0], [0.05, 0.0]])
    e = np.array([[1.0, 0.0], [0.0, -1.0]])
    np.testing.assert_allclose(forces.headings(vel, e), [[0.0, 1.0], [0.0, -1.0]])


def test_parked_humans_far_away_exert_nothing() -> None:
    pairs = _pairs(np.array([[0.0, 0.0], [-1.0e4, 0.0]]))
    assert np.all(_agents(pairs, np.tile([1.0, 0.0], (2, 1))) == 0.0)


# Walls and obstacles -----------------------------------------------------


def test_walls_push_away_from_the_nearer_wall_and_cancel_in_the_middle() -> None:
    pos = np.array([[3.0, 1.1], [3.0, -1.1], [3.0, 0.0], [3.0, 1.25]])
    accel = forces.wall_accel(pos, np.full(4, 0.25), 1.5, P.wall_strength_mps2, P.wall_range_m)
    assert np.all(accel[:, 0] == 0.0)
    assert accel[0, 1] < 0.0 < accel[1, 1]
    np.testing.assert_allclose(accel[0, 1], -accel[1, 1])
    assert abs(accel[2, 1]) < 1e-9
    # Touching the top wall: A_w, less the far wall's tail.
    np.testing.assert_allclose(accel[3, 1], -P.wall_strength_mps2 * (1.0 - np.exp(-2.5 / P.wall_range_m)))


def test_an_obstacle_pushes_away_from_its_nearest_point_and_none_push_nothing() -> None:
    hall = Hallway(10.0, 3.0, (Box(4.0, -0.5, 5.0, 0.5),))
    pos = np.array([[3.5, 0.0], [4.5, 0.9], [8.0, 0.0]])
    accel = forces.obstacle_accel(hall, pos, np.full(3, 0.25), P.wall_strength_mps2, P.wall_range_m)
    assert accel[0, 0] < 0.0 and abs(accel[0, 1]) < 1e-12  # left of the box: pushed -x
    assert accel[1, 1] > 0.0 and abs(accel[1, 0]) < 1e-12  # above it: pushed +y
    np.testing.assert_allclose(accel[0, 0], -P.wall_strength_mps2 * np.exp(-0.25 / P.wall_range_m))
    # Far from it: the exponential tail, still pointing away.
    np.testing.assert_allclose(accel[2], [P.wall_strength_mps2 * np.exp(-2.75 / P.wall_range_m), 0.0])
    bare = forces.obstacle_accel(Hallway(10.0, 3.0), pos, np.full(3, 0.25), P.wall_strength_mps2, P.wall_range_m)
    assert np.all(bare == 0.0)


# Robot -------------------------------------------------------------------


def test_the_robot_term_is_its_repulsion_on_each_human_and_zero_without_a_robot() -> None:
    pos = np.array([[0.0, 0.0], [3.0, 0.5]])
    headings_W = np.tile([1.0, 0.0], (2, 1))
    pairs = _pairs(pos, robot_xy_W=np.array([0.8, 0.0]))
    px, py = forces.agent_pair_accels(pairs, forces.fov_weights(pairs, headings_W, P.fov_lambda), P.agent_range_m)
    none = np.zeros(2, dtype=bool)
    robot = forces.robot_accel(pairs, px, py, none, np.ones(2), headings_W, None, P.tau_s)
    np.testing.assert_array_equal(robot, np.column_stack([px[:, -1], py[:, -1]]))
    assert robot[0, 0] < 0.0  # the robot is just ahead of human 0: pushed back
    np.testing.assert_allclose(robot[0, 0], -P.agent_strength_mps2 * np.exp(-(0.8 - 0.55) / P.agent_range_m))
    alone = _pairs(pos)
    ax, ay = forces.agent_pair_accels(alone, forces.fov_weights(alone, headings_W, P.fov_lambda), P.agent_range_m)
    assert np.all(forces.robot_accel(alone, ax, ay, none, np.ones(2), headings_W, None, P.tau_s) == 0.0)


def test_the_robot_term_adds_the_steer_of_a_human_overtaking_the_robot() -> None:
    pos = np.array([[0.0, -0.75]])
    pairs = _pairs(pos, robot_xy_W=np.array([2.0, -0.75]))
    px, py = np.zeros((1, 2)), np.zeros((1, 2))
    e = np.array([[0.8, 0.6]])
    lane = np.array([[1.0, 0.0]])
    accel = forces.robot_accel(pairs, px, py, np.array([True]), np.array([1.5]), e, lane, P.tau_s)
    np.testing.assert_allclose(accel, 1.5 * (e - lane) / P.tau_s)


def test_humans_react_to_the_robot_through_the_agents_term() -> None:
    hall = Hallway(10.0, 3.0)
    crowd = Crowd(hall, np.array([[5.0, -0.75]]), np.array([1.0]), np.array([0.0]), np.array([-0.75]), np.array([0.25]), np.random.default_rng(0))
    crowd.step(0.05)
    assert crowd.last_forces is not None
    without = crowd.last_forces.agents_W.copy()
    assert np.all(without == 0.0)
    crowd.step(0.05, np.array([5.0, -0.15]), np.zeros(2), 0.3)
    terms = crowd.last_forces
    assert terms.agents_W[0, 1] < 0.0  # pushed away from the robot beside them
    np.testing.assert_array_equal(terms.robot_W, terms.agents_W)  # the only other agent
    np.testing.assert_array_equal(crowd.robot_accel_W, terms.robot_W)


# The sum -----------------------------------------------------------------


def test_the_step_sums_the_terms_in_their_order_and_zeroes_parked_slots() -> None:
    hall = Hallway(12.0, 3.0, (Box(6.0, -1.5, 7.0, -0.5),))
    rng = np.random.default_rng(4)
    n = 8
    crowd = Crowd(
        hall,
        np.column_stack([np.linspace(1.0, 11.0, n), rng.uniform(-0.3, 1.2, n)]),
        np.where(np.arange(n) % 2 == 0, 1.0, -1.0),
        np.array([0.0, 1.2, 1.0, 0.0, 1.5, 0.8, 1.1, 1.3]),
        np.full(n, 0.0),
        np.full(n, 0.25),
        rng,
    )
    crowd.step(0.05, np.array([3.0, 0.0]), np.array([1.0, 0.0]), 0.3)
    crowd.active[5] = False
    before = crowd.positions_W.copy()
    crowd.step(0.05, np.array([3.05, 0.0]), np.array([1.0, 0.0]), 0.3)
    t = crowd.last_forces
    assert t is not None
    assert forces.ForceTerms.SUMMED == ("driving", "anchors", "agents", "walls", "obstacles")
    expected = t.driving_W + t.anchors_W
    for name in forces.ForceTerms.SUMMED[2:]:
        expected = expected + getattr(t, f"{name}_W")
    expected[~crowd.active] = 0.0
    np.testing.assert_array_equal(crowd.total_accel_W, expected)
    assert np.all(t.anchors_W[[0, 3]] != 0.0) and np.all(t.anchors_W[[1, 2, 4, 6, 7]] == 0.0)
    assert np.all(crowd.positions_W[5] == before[5])
