"""The hallway world: grid geometry, walls, boxes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.world import GRID_RESOLUTION_M, Area, Box, Hallway


def test_grid_covers_the_hallway_at_5cm_with_walls_occupied() -> None:
    hall = Hallway(50.0, 3.0)
    g = hall.grid
    assert g.resolution_m == GRID_RESOLUTION_M
    assert g.cols * g.resolution_m == pytest.approx(50.0)
    _, ys = g.cell_centres()
    inside = np.abs(ys) < 1.5
    assert not hall.static_occupied[inside].any()
    assert hall.static_occupied[~inside].all()
    assert not hall.static_occupied.flags.writeable


def test_box_is_rasterised_and_blocks_discs() -> None:
    hall = Hallway(10.0, 3.0, (Box(4.0, -0.5, 5.0, 0.5),))
    row, col = hall.grid.world_to_cell(np.array([4.5, 0.0]))
    assert hall.static_occupied[row, col]
    assert not hall.is_free(np.array([[4.5, 0.0]]), 0.25)[0]
    assert not hall.is_free(np.array([[3.9, 0.0]]), 0.25)[0]
    assert hall.is_free(np.array([[3.5, 0.0]]), 0.25)[0]
    assert hall.box_clearance(np.array([[3.0, 0.0]]))[0] == pytest.approx(1.0)


@pytest.mark.parametrize("length, width", [(0.0, 3.0), (10.0, -1.0)])
def test_bad_sizes_are_rejected(length: float, width: float) -> None:
    with pytest.raises(ValueError):
        Hallway(length, width)


def _door_world() -> Hallway:
    """A 20 m hallway with a 1 m door at x = 10 in its top wall into a 4 x 3 m room."""
    return Hallway(
        20.0, 3.0, areas=(Area(9.5, 1.5, 10.5, 1.7, "door"), Area(8.0, 1.7, 12.0, 4.7, "room"))
    )


def _occupied(hall: Hallway, x: float, y: float) -> bool:
    row, col = hall.grid.world_to_cell(np.array([x, y]))
    return bool(hall.static_occupied[row, col])


def test_areas_are_rasterised_as_free_space_with_walls_around_them() -> None:
    hall = _door_world()
    assert not hall.straight
    assert not _occupied(hall, 10.0, 1.6)  # the door
    assert _occupied(hall, 8.5, 1.6)  # the wall beside it
    assert not _occupied(hall, 11.5, 4.0)  # the room
    assert _occupied(hall, 12.1, 3.0) and _occupied(hall, 10.0, 4.8)  # the room's walls
    assert hall.wall_clearance(np.array([[10.0, 3.2]]))[0] == pytest.approx(1.5, abs=0.03)


def test_rays_pass_through_the_door_and_stop_at_walls_and_closed_ends() -> None:
    hall = _door_world()
    ox, oy = np.array([10.0, 5.0]), np.array([0.0, 0.0])
    c, s = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    ranges = hall.ray_free_range(ox, oy, c, s)
    assert ranges[0] == pytest.approx(4.7) and ranges[1] == pytest.approx(1.5)
    assert hall.ray_free_range(np.array([5.0]), np.array([0.0]), np.array([1.0]), np.array([0.0]))[0] > 1e9
    closed = Hallway(20.0, 3.0, open_ends=(True, False))
    assert closed.ray_free_range(np.array([5.0]), np.array([0.0]), np.array([1.0]), np.array([0.0]))[0] == pytest.approx(15.0)
    assert not closed.is_free(np.array([[19.9, 0.0]]), 0.25)[0]
    assert closed.segment_clear(np.array([[5.0, 0.0]]), np.array([[10.0, 0.0]]))[0]
    assert not hall.segment_clear(np.array([[5.0, 0.0]]), np.array([[11.0, 3.0]]))[0]


def test_push_inside_moves_a_disc_out_of_a_wall_along_its_normal() -> None:
    hall = _door_world()
    pos = np.array([[5.0, 1.4]])
    hall.push_inside(pos, np.array([0.25]), np.array([True]))
    assert pos[0, 1] == pytest.approx(1.25, abs=0.03) and pos[0, 0] == pytest.approx(5.0)
