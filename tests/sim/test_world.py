"""The hallway world: grid geometry, walls, boxes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.world import GRID_RESOLUTION_M, Box, Hallway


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
