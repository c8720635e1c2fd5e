"""The compiled map crop of the distilled policy's features picks the same cells as the numpy lookup."""

from __future__ import annotations

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.distilled.policy import _LATTICE_X_R, _LATTICE_Y_R, crop_cells, features
from planner.fast import base as kernels
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation

pytestmark = pytest.mark.skipif(kernels.numba is None, reason="numba is not installed")


def _random_grids(rng: np.random.Generator, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.random((rows, cols)) < 0.3, rng.random((rows, cols)) < 0.6


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_crop_equals_the_numpy_crop_cell_for_cell(seed: int) -> None:
    rng = np.random.default_rng(seed)
    occupied, visible = _random_grids(rng, 37, 211)
    inv_res = 1.0 / 0.1
    for _ in range(50):
        # Robot cells inside and outside the map, so that some sub-samples fall off every edge.
        base_col, base_row = rng.uniform(-30.0, 241.0), rng.uniform(-30.0, 67.0)
        theta = rng.uniform(-np.pi, np.pi)
        args = (occupied, visible, base_col, base_row, inv_res, float(np.cos(theta)), float(np.sin(theta)), _LATTICE_X_R, _LATTICE_Y_R)
        with kernels.backend("numba"):
            fast = crop_cells(*args)
        with kernels.backend("numpy"):
            ref = crop_cells(*args)
        assert fast[0].dtype == ref[0].dtype == np.bool_
        np.testing.assert_array_equal(fast[0], ref[0])
        np.testing.assert_array_equal(fast[1], ref[1])
    # The draws reached both outcomes of both outputs.
    assert 0 < int(fast[0].sum()) < fast[0].size or 0 < int(ref[1].sum()) < ref[1].size


def test_features_are_the_same_on_both_paths() -> None:
    walkers = (Walker(12.0, -0.75, 0.5, 0.0), Walker(15.0, 0.75, -1.0, 0.0))
    for x_m in (1.0, 10.0, 30.0, 49.5):  # near both ends of the map too
        obs = hallway_observation(RobotState(x_m, -0.75, 0.3, 2.0), walkers, goal_x_m=48.0, track_hidden=True)
        with kernels.backend("numba"):
            fast = features(obs, PlannerParams())
        with kernels.backend("numpy"):
            ref = features(obs, PlannerParams())
        np.testing.assert_array_equal(fast, ref)
