"""Where humans aim: lane tilt, detours round boxes, overtaking slower bodies (the robot included)."""

from __future__ import annotations

import numpy as np

from sim import forces, steering
from sim.crowd import CrowdParams
from sim.world import Box, Hallway

P = CrowdParams()


def _targets(
    positions_W: np.ndarray,
    velocities_W: np.ndarray,
    desired_speeds_mps: np.ndarray,
    robot_xy_W: np.ndarray | None = None,
    robot_velocity_W: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Overtaking targets of humans in the right-hand lane (-0.75 m) of a 3 m hallway, all walking +x."""
    n = len(positions_W)
    radii = np.full(n, 0.25)
    others = radii if robot_xy_W is None else np.append(radii, 0.3)
    reach = radii[:, None] + others[None, :]
    gain = P.agent_strength_mps2 * np.exp(reach / P.agent_range_m)
    pairs = forces.pair_geometry(positions_W, velocities_W, robot_xy_W, robot_velocity_W, gain, reach)
    return steering.overtake_targets(
        np.full(n, -0.75),
        pairs,
        np.ones(n),
        desired_speeds_mps,
        np.ones(n, dtype=bool),
        radii,
        1.5,
        P.overtake_lookahead_m,
        P.overtake_margin_mps,
    )


def test_the_desired_direction_heads_for_the_exit_tilted_towards_the_target() -> None:
    pos = np.array([[1.0, 0.0], [1.0, -0.75], [8.0, 0.5]])
    e = steering.desired_directions(pos, np.array([1.0, 1.0, -1.0]), np.array([-0.75, -0.75, 0.75]), P.lane_gain_per_m)
    np.testing.assert_allclose(np.hypot(e[:, 0], e[:, 1]), 1.0)
    assert e[0, 0] > 0.0 and e[0, 1] < 0.0  # above the lane: down towards it
    np.testing.assert_allclose(e[1], [1.0, 0.0])  # in the lane: straight on
    assert e[2, 0] < 0.0 and e[2, 1] > 0.0  # walking -x, below the lane: up


def test_a_slower_walker_ahead_is_overtaken_on_the_left() -> None:
    pos = np.array([[2.0, -0.75], [4.0, -0.75]])
    vel = np.array([[1.5, 0.0], [0.5, 0.0]])
    target, by_robot = _targets(pos, vel, np.array([1.5, 0.5]))
    np.testing.assert_allclose(target, [-0.75 + 0.5 + 0.15, -0.75])
    assert not by_robot.any()


def test_an_oncoming_walker_or_one_out_of_the_way_is_not_overtaken() -> None:
    pos = np.array([[2.0, -0.75], [4.0, -0.75], [5.0, 0.5]])
    vel = np.array([[1.5, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    target, _ = _targets(pos, vel, np.array([1.5, 1.0, 0.0]))
    np.testing.assert_allclose(target, -0.75)


def test_a_walker_too_far_ahead_is_not_overtaken_yet() -> None:
    pos = np.array([[2.0, -0.75], [2.0 + P.overtake_lookahead_m + 0.1, -0.75]])
    target, _ = _targets(pos, np.array([[1.5, 0.0], [0.5, 0.0]]), np.array([1.5, 0.5]))
    np.testing.assert_allclose(target, -0.75)


def test_overtaking_a_standing_robot_is_flagged_as_the_robots_doing() -> None:
    pos = np.array([[2.0, -0.75]])
    target, by_robot = _targets(pos, np.array([[1.2, 0.0]]), np.array([1.2]), np.array([4.0, -0.75]), np.zeros(2))
    np.testing.assert_allclose(target, [-0.75 + 0.55 + 0.15])
    assert by_robot.tolist() == [True]
    # A robot driving ahead faster than the walker wants to walk is not in the way.
    target, by_robot = _targets(pos, np.array([[1.2, 0.0]]), np.array([1.2]), np.array([4.0, -0.75]), np.array([2.0, 0.0]))
    np.testing.assert_allclose(target, [-0.75])
    assert by_robot.tolist() == [False]


def test_a_box_in_the_lane_moves_the_lane_to_its_roomier_side() -> None:
    hall = Hallway(12.0, 3.0, (Box(5.0, -1.5, 6.0, -0.3),))
    pos = np.array([[3.0, -0.75], [0.5, -0.75], [3.0, 0.75]])
    lanes = steering.detour_lanes(pos, np.full(3, 0.25), np.ones(3), np.array([-0.75, -0.75, 0.75]), hall)
    # Within 3 m: aim above the box (more room there); too far yet, or not blocked: keep the lane.
    np.testing.assert_allclose(lanes, [-0.3 + 0.35, -0.75, 0.75])
