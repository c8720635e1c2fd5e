"""Ray-cast sensors: exact ray geometry, occlusion by bodies, visibility grid, who is seen."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.sensors import SensorParams, SensorSuite, cast_rays
from sim.world import Area, Hallway


def _cell_visible(visible: np.ndarray, hall: Hallway, x: float, y: float) -> bool:
    row, col = hall.grid.world_to_cell(np.array([x, y]))
    return bool(visible[row, col])


@settings(max_examples=40, deadline=None)
@given(
    d=st.floats(1.0, 6.0),
    angle=st.floats(-np.pi, np.pi),
    r=st.floats(0.1, 0.5),
)
def test_a_ray_through_a_disc_centre_stops_at_its_surface(d: float, angle: float, r: float) -> None:
    hall = Hallway(40.0, 40.0)
    origin = np.array([20.0, 0.0])
    centre = origin + d * np.array([np.cos(angle), np.sin(angle)])
    ranges, hit = cast_rays(origin, np.array([angle]), 30.0, hall, centre[None], np.array([r]))
    assert hit[0] == 0
    assert np.isclose(ranges[0], d - r, atol=1e-9)


def test_rays_end_at_walls_and_max_range() -> None:
    hall = Hallway(50.0, 3.0)
    angles = np.array([np.pi / 2, -np.pi / 2, 0.0, np.pi / 4])
    ranges, hit = cast_rays(np.array([10.0, 0.5]), angles, 8.0, hall, np.zeros((0, 2)), np.zeros(0))
    assert np.allclose(ranges, [1.0, 2.0, 8.0, np.sqrt(2.0)])
    assert np.all(hit == -1)


def test_a_human_right_in_front_hides_the_cells_behind_them() -> None:
    hall = Hallway(25.0, 3.0)
    sensors = SensorSuite(hall)
    robot = (2.0, -0.75, 0.0)
    empty = sensors.update(*robot, np.zeros((0, 2)), np.zeros(0))
    blocked = sensors.update(*robot, np.array([[3.0, -0.75]]), np.array([0.25]))
    for x in (5.0, 7.0, 10.0):
        assert _cell_visible(empty.visible, hall, x, -0.75)
        assert not _cell_visible(blocked.visible, hall, x, -0.75)
    # Cells between robot and human, and beside the shadow, stay visible.
    assert _cell_visible(blocked.visible, hall, 2.5, -0.75)
    assert _cell_visible(blocked.visible, hall, 5.0, 1.0)
    assert _cell_visible(blocked.visible, hall, 1.0, -0.75)  # behind the robot: back camera and lidar
    assert blocked.visible.sum() < empty.visible.sum()


def test_only_humans_a_ray_reaches_are_seen() -> None:
    hall = Hallway(25.0, 3.0)
    sensors = SensorSuite(hall)
    humans = np.array([[3.0, -0.75], [6.0, -0.75], [5.0, 0.9], [40.0, 0.0]])
    reading = sensors.update(2.0, -0.75, 0.0, humans, np.full(4, 0.25))
    assert reading.seen_humans.tolist() == [True, False, True, False]


def test_lidar_hits_lie_on_walls_or_bodies_and_noise_is_optional() -> None:
    hall = Hallway(25.0, 3.0)
    humans = np.array([[4.0, 0.0]])
    clean = SensorSuite(hall).update(10.0, 0.0, 0.3, humans, np.array([0.25]))
    on_wall = np.isclose(np.abs(clean.laser_W[:, 1]), 1.5, atol=1e-6)
    on_body = np.isclose(np.hypot(*(clean.laser_W - humans[0]).T), 0.25, atol=1e-6)
    assert np.all(on_wall | on_body)
    assert on_body.any()
    noisy = SensorSuite(hall, SensorParams(range_noise_std_m=0.05), np.random.default_rng(1)).update(10.0, 0.0, 0.3, humans, np.array([0.25]))
    assert not np.allclose(noisy.lidar_ranges_m, clean.lidar_ranges_m)
    assert np.abs(noisy.lidar_ranges_m - clean.lidar_ranges_m).max() < 0.5


def test_cameras_see_farther_than_the_lidar_only_inside_their_fans() -> None:
    hall = Hallway(50.0, 3.0)
    reading = SensorSuite(hall).update(20.0, 0.0, 0.0, np.zeros((0, 2)), np.zeros(0))
    assert _cell_visible(reading.visible, hall, 30.0, 0.0)  # 10 m ahead: front camera (12 m)
    assert _cell_visible(reading.visible, hall, 10.5, 0.0)  # behind: back camera
    assert not _cell_visible(reading.visible, hall, 34.0, 0.0)  # beyond every range


def test_the_lidars_own_visibility_is_asked_for_and_ends_at_its_range() -> None:
    hall = Hallway(50.0, 3.0)
    suite = SensorSuite(hall)
    assert suite.update(20.0, 0.0, 0.0, np.zeros((0, 2)), np.zeros(0)).lidar_visible is None
    reading = suite.update(20.0, 0.0, 0.0, np.zeros((0, 2)), np.zeros(0), lidar_visibility=True)
    lidar = reading.lidar_visible
    assert lidar is not None
    assert _cell_visible(lidar, hall, 27.5, 0.0) and _cell_visible(lidar, hall, 12.5, 0.0)  # within 8 m
    assert not _cell_visible(lidar, hall, 30.0, 0.0) and not _cell_visible(lidar, hall, 10.5, 0.0)  # cameras only
    assert not (lidar & ~reading.visible).any()  # a part of the whole suite's view


def test_a_room_is_seen_only_through_its_door_and_a_corner_hides_a_cross_corridor() -> None:
    room = Hallway(20.0, 3.0, areas=(Area(9.5, 1.5, 10.5, 1.7, "door"), Area(8.0, 1.7, 12.0, 4.7, "room")))
    suite = SensorSuite(room)
    person = np.array([[10.8, 4.0]])
    beside = suite.update(4.0, -0.75, 0.0, person, np.array([0.25]))
    assert not beside.seen_humans[0] and not _cell_visible(beside.visible, room, 10.8, 4.0)
    below = suite.update(10.0, 0.0, 0.0, person, np.array([0.25]))
    assert below.seen_humans[0] and _cell_visible(below.visible, room, 10.0, 4.0)
    cross = Hallway(30.0, 3.0, areas=(Area(13.5, 1.5, 16.5, 9.5, "corridor"),))
    suite = SensorSuite(cross)
    walker = np.array([[15.0, 4.5]])
    assert not suite.update(8.0, -0.75, 0.0, walker, np.array([0.25])).seen_humans[0]
    assert suite.update(15.0, 0.0, 0.0, walker, np.array([0.25])).seen_humans[0]
