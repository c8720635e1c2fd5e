"""The detector: map returns, clusters, people by size and shape; the Kalman filter; obstacle returns."""

from __future__ import annotations

import numpy as np

from perception import DetectorParams, StaticMap, obstacle_returns, segment_scan
from perception.kalman import ConstantVelocityKF
from planner.state import GridSpec, HumanTrack
from sim.sensors import SensorSuite
from sim.world import Box
from tests.perception.scenes import ROBOT_W, hallway


def _scan(boxes: tuple[Box, ...], humans: np.ndarray) -> tuple[np.ndarray, StaticMap]:
    hall = hallway(*boxes)
    reading = SensorSuite(hall).update(float(ROBOT_W[0]), float(ROBOT_W[1]), 0.0, humans, np.full(len(humans), 0.25))
    return reading.laser_W, StaticMap(hall.grid, hall.static_occupied)


def test_walls_are_the_map_and_two_bodies_are_two_people_where_they_stand() -> None:
    bodies = np.array([[5.0, 1.0], [7.0, -0.8]])
    points, smap = _scan((), bodies)
    seg = segment_scan(points, ROBOT_W, smap)
    assert seg.static.sum() > 0.8 * len(points)  # the walls (also past the open ends)
    found = np.array([d.position_W for d in seg.detections])
    assert len(found) == 2
    for body in bodies:
        assert np.min(np.hypot(*(found - body).T)) < 0.03  # the fitted circle is the body


def test_an_unmapped_wall_is_no_person_and_a_narrow_post_is() -> None:
    # The box is left out of the map the detector gets: its face is a wide straight cluster.
    hall = hallway(Box(6.0, -1.0, 6.2, 1.0))
    reading = SensorSuite(hall).update(float(ROBOT_W[0]), float(ROBOT_W[1]), 0.0, np.zeros((0, 2)), np.zeros(0))
    bare = hallway()
    seg = segment_scan(reading.laser_W, ROBOT_W, StaticMap(bare.grid, bare.static_occupied))
    assert seg.detections == ()
    assert len(seg.people) >= 1 and not seg.people.any()
    obstacles = obstacle_returns(reading.laser_W, StaticMap(bare.grid, bare.static_occupied), ())
    assert len(obstacles) > 20 and np.all(np.abs(obstacles[:, 0] - 6.0) < 0.01)


def test_obstacle_returns_leave_out_the_map_and_the_tracked_bodies() -> None:
    bodies = np.array([[5.0, 1.0], [7.0, -0.8]])
    points, smap = _scan((), bodies)
    track = HumanTrack(track_id=1, position_W=bodies[0], velocity_W=np.zeros(2), history_W=bodies[:1], history_dt_s=0.1)
    rest = obstacle_returns(points, smap, (track,))
    assert len(rest) > 0
    # Only the untracked body's returns are left.
    assert np.all(np.hypot(*(rest - bodies[1]).T) < 0.3)


def test_the_kalman_filter_learns_a_constant_velocity() -> None:
    kf = ConstantVelocityKF(np.array([0.0, 0.0]), 0.0)
    for k in range(1, 30):
        kf.predict(0.1 * k)
        kf.update(np.array([1.2 * 0.1 * k, -0.5 * 0.1 * k]))
    assert np.allclose(kf.velocity_W, [1.2, -0.5], atol=0.05)
    assert np.allclose(kf.predicted(3.9), [1.2 * 3.9, -0.5 * 3.9], atol=0.1)


def test_a_body_half_hidden_behind_another_is_a_partial_view_put_where_it_stands() -> None:
    # The near body hides the left half of the far one, seen from the robot at (2, 0).
    bodies = np.array([[4.0, 0.25], [7.0, 0.0]])
    points, smap = _scan((), bodies)
    seg = segment_scan(points, ROBOT_W, smap)
    by_x = sorted(seg.detections, key=lambda d: float(d.position_W[0]))
    assert len(by_x) == 2
    near, far = by_x
    assert not near.partial and far.partial
    assert np.hypot(*(far.position_W - bodies[1])) < 0.05


def _body_returns(distance_m: float, beam_deg: float, radius_m: float = 0.25) -> np.ndarray:
    """The returns ``(K, 2)`` of a body of ``radius_m`` at ``(distance_m, 0)`` seen from the origin."""
    half = np.arcsin(radius_m / distance_m)
    a = np.arange(-half, half, np.deg2rad(beam_deg)) + 0.37 * np.deg2rad(beam_deg)  # beams off its centre
    a = a[np.abs(a) < half]
    along = distance_m * np.cos(a) - np.sqrt(np.maximum(radius_m**2 - (distance_m * np.sin(a)) ** 2, 0.0))
    return np.stack([along * np.cos(a), along * np.sin(a)], axis=1)


def test_a_wall_seen_edge_on_is_no_person_with_max_depth_ratio_and_bodies_stay_people() -> None:
    empty = StaticMap(GridSpec(-10.0, -10.0, 0.1, 200, 200), np.zeros((200, 200), dtype=bool))
    sensor = np.zeros(2)
    edge_on = DetectorParams(max_depth_ratio=1.5)
    # two returns 0.19 m apart on a wall 1.5 m to the side, 6 m ahead: sparse enough to be a cluster of their own
    wall = np.array([[5.85, -1.5], [6.04, -1.5]])
    assert len(segment_scan(wall, sensor, empty).detections) == 1  # the default detector (the simulator's) takes it
    assert segment_scan(wall, sensor, empty, edge_on).detections == ()
    found = 0
    for beam_deg in (0.25, 0.5, 1.0, 2.0):
        for distance in (1.0, 2.0, 4.0, 6.0, 8.0):
            pts = _body_returns(distance, beam_deg)
            plain = segment_scan(pts, sensor, empty).detections
            edge = segment_scan(pts, sensor, empty, edge_on).detections
            assert len(edge) == len(plain)  # a body the default detector finds, the edge-on rule keeps
            for det in edge:
                assert abs(det.position_W[0] - distance) < 0.3 and abs(det.position_W[1]) < 0.1
            found += len(edge)
    assert found == 18  # all but 2 degree beams at 6 and 8 m (returns over 0.2 m apart: no cluster)
