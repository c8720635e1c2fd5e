"""Local costmap, visibility and frontier on hand-built hallway scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.mapping import (
    StaticClearance,
    build_local_map,
    static_collision_prob,
    unexplained_laser,
    window_grid,
)
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation


def _scene(walkers: tuple[Walker, ...] = (Walker(7.0, -0.75, 0.5),), robot_y: float = -0.75):
    obs = hallway_observation(RobotState(5.0, robot_y, 0.0, 0.5), walkers, goal_x_m=48.0)
    return obs, build_local_map(obs, (-5.0, 15.0, -5.0, 5.0), 0.05, 0.4, 0.5)


def test_costmap_is_lethal_at_the_wall_and_decays_into_the_hallway() -> None:
    _, m = _scene()
    xy = np.array([[[8.0, y]] for y in (1.4, 1.25, 1.1, 1.0, 0.5, 0.0)])  # (6, 1, 2)
    p = static_collision_prob(m, xy)
    assert p[0] == 1.0 and p[1] == 1.0  # within the robot radius of the wall at y = 1.5
    assert 0.0 < p[2] < 1.0 and p[3] < p[2]
    assert p[4] == 0.0 and p[5] == 0.0
    # Outside the window counts as lethal.
    assert static_collision_prob(m, np.array([[[40.0, 0.0]]]))[0] == 1.0


def test_walker_casts_an_unknown_shadow_with_a_frontier_whose_normals_face_the_seen_side() -> None:
    _, m = _scene()
    xs, ys = m.grid.cell_centres()
    assert m.unknown.any()
    shadow_x = xs[np.nonzero(m.unknown.any(axis=0))[0]]
    assert shadow_x.min() > 7.0  # behind the walker, seen from x = 5
    assert m.frontier_W.shape[0] > 0
    assert np.all(m.frontier_W[:, 0] > 6.5)
    np.testing.assert_allclose(np.linalg.norm(m.frontier_normal_W, axis=1), 1.0, atol=1e-6)
    # The frontier on the left edge of the shadow faces away from it (towards +y or back to the robot).
    left = m.frontier_W[:, 1] > -0.4
    assert np.mean(m.frontier_normal_W[left, 1] > 0.0) > 0.8


def test_peeking_sideways_shrinks_the_shadow_in_the_passing_lane() -> None:
    _, behind = _scene(robot_y=-0.75)
    _, aside = _scene(robot_y=0.3)
    _, ys = behind.grid.cell_centres()
    lane = ys > 0.2
    assert aside.unknown[lane].sum() < behind.unknown[lane].sum()


def test_empty_hallway_has_no_frontier_within_range() -> None:
    _, m = _scene(walkers=())
    xs, _ = m.grid.cell_centres()
    near = np.abs(m.frontier_W[:, 0] - 5.0) < 8.0
    assert not near.any()
    assert not m.unknown[:, np.abs(xs - 5.0) < 8.0].any()


def test_laser_hits_on_tracked_bodies_are_not_obstacles() -> None:
    obs, _ = _scene()
    hits = np.array([[6.75, -0.75], [9.0, 0.0]])
    obs = type(obs)(**{**obs.__dict__, "laser_W": hits})
    kept = unexplained_laser(obs, 0.25)
    np.testing.assert_allclose(kept, [[9.0, 0.0]])
    m = build_local_map(obs, (-5.0, 15.0, -5.0, 5.0), 0.05, 0.4, 0.5)
    assert static_collision_prob(m, np.array([[[9.0, 0.0]], [[6.75, -0.75]]])).tolist()[0] == 1.0
    assert static_collision_prob(m, np.array([[[6.75, -0.75]]]))[0] < 1.0


def test_window_snaps_to_the_map_cells_and_slices_like_nearest_lookup() -> None:
    obs, _ = _scene()
    grid = window_grid(obs, (3.01, 9.37, -2.0, 2.0), 0.05)
    assert (grid.origin_x_m - obs.grid.origin_x_m) / 0.05 == pytest.approx(round((grid.origin_x_m - obs.grid.origin_x_m) / 0.05))
    coarse = build_local_map(obs, (3.01, 9.37, -2.0, 2.0), 0.1, 0.4, 0.5)
    fine = build_local_map(obs, (3.01, 9.37, -2.0, 2.0), 0.05, 0.4, 0.5)
    # Same geometry at two resolutions: lethal band at the walls, shadow behind the walker.
    for m in (coarse, fine):
        assert static_collision_prob(m, np.array([[[6.0, 1.3]]]))[0] == 1.0
        assert m.unknown.any()


def test_cached_static_clearance_matches_a_fresh_transform_inside_the_hallway() -> None:
    obs, fresh = _scene()
    cached = build_local_map(obs, (-5.0, 15.0, -5.0, 5.0), 0.05, 0.4, 0.5, static_clearance=StaticClearance())
    np.testing.assert_allclose(cached.cost[:, 5:-5], fresh.cost[:, 5:-5])
    np.testing.assert_array_equal(cached.frontier_W, fresh.frontier_W)
    # A new obstacle seen by the laser is added even with the cache.
    box = dataclasses.replace(obs, laser_W=np.array([[9.0, 0.0]]))
    with_hit = build_local_map(box, (-5.0, 15.0, -5.0, 5.0), 0.05, 0.4, 0.5, static_clearance=StaticClearance())
    assert static_collision_prob(with_hit, np.array([[[9.0, 0.1]]]))[0] == 1.0


def test_the_kept_static_cost_is_the_cost_of_the_cached_clearance_cell_for_cell() -> None:
    """The whole map's cost is kept per map and arguments; windows slice it, inside the map and out."""
    from planner.mapping import build_costmap, static_cost_from_clearance

    obs, _ = _scene()
    cache = StaticClearance()
    for bounds in ((-5.0, 15.0, -5.0, 5.0), (3.01, 9.37, -1.0, 1.2), (40.0, 80.0, -2.0, 2.0)):
        for radius_m, inflation_m in ((0.3, 0.4), (0.25, 0.0)):
            costmap = build_costmap(dataclasses.replace(obs, robot_radius_m=radius_m), bounds, 0.05, inflation_m, 0.5,
                                    static_clearance=cache)
            expected = static_cost_from_clearance(costmap.clearance_m, radius_m + 0.025, inflation_m, 0.5)
            np.testing.assert_array_equal(costmap.cost, expected)
