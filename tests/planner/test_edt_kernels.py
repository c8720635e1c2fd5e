"""The compiled nearest-cell distance transform (``planner.fast.risk``), against scipy's, and the guard's Psi drawn with it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from planner.critics.visibility_rho import unseen_psi
from planner.peek_pass import make_peek_planner
from planner.risk import nearest_cells
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation


@pytest.mark.parametrize("seed", range(6))
def test_the_distances_are_scipys_and_each_nearest_cell_is_a_target_that_far(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows, cols = (int(n) for n in rng.integers(1, 90, size=2))
    target = rng.random((rows, cols)) < rng.uniform(0.002, 0.8)
    target[int(rng.integers(rows)), int(rng.integers(cols))] = True
    d2, near_row, near_col = nearest_cells(target)
    _, (s_row, s_col) = ndimage.distance_transform_edt(~target, return_indices=True)
    r_idx, c_idx = np.indices(target.shape)
    np.testing.assert_array_equal(d2, (s_row - r_idx) ** 2 + (s_col - c_idx) ** 2)
    assert target[near_row, near_col].all()
    np.testing.assert_array_equal(d2, (near_row - r_idx) ** 2 + (near_col - c_idx) ** 2)


def test_no_target_gives_minus_one_everywhere() -> None:
    d2, row, col = nearest_cells(np.zeros((3, 4), dtype=bool))
    assert (d2 == -1).all() and (row == -1).all() and (col == -1).all()


def test_the_guard_psi_start_in_the_same_reachable_unseen_cells_as_peeks() -> None:
    """Same draws from the same reachable cells: only the aim of equally near seen cells may differ."""
    obs = hallway_observation(
        RobotState(10.0, -0.75, 0.0, 2.0), (Walker(12.0, -0.75, 0.5, 0.0), Walker(17.0, 0.7, -1.0, 0.0)), goal_x_m=48.0
    )
    ctx = make_peek_planner().build_context(obs)
    guard_ctx = dataclasses.replace(ctx, guard_approximations=True)
    peek_psi, guard_psi = unseen_psi(ctx), unseen_psi(guard_ctx)
    assert peek_psi.shape == guard_psi.shape and peek_psi.shape[0] == ctx.params.psi_samples
    # The start cells (step 0 of the walk is one step on from them) lie in the same unknown region.
    speed_m = ctx.params.human_top_speed_mps * ctx.params.dt_s + 1e-9
    start_gap = np.linalg.norm(peek_psi[:, 0] - guard_psi[:, 0], axis=1)
    assert (start_gap <= 2 * speed_m).all()
    assert np.mean(start_gap < 1e-12) > 0.5  # most walkers aim the same way


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_psi_walk_is_the_numpy_walk_of_the_same_draws(seed: int) -> None:
    """``planner.fast.risk.psi_walks`` against the numpy walk of ``planner.risk`` from the same cells and draws."""
    from bench.scenes import standard_scene
    from planner.fast import risk as fast_risk
    from planner.risk import _psi_walks, sample_unseen_humans, unseen_in_reach

    ctx = make_peek_planner().build_context(standard_scene(20, np.random.default_rng(seed), 0.1 * seed))
    p, local, eye = ctx.params, ctx.local, ctx.states[0, 0, :2]
    res = local.grid.resolution_m
    args = (local, eye, p.psi_samples, p.human_top_speed_mps, p.psi_min_speed_fraction,
            p.psi_spread_rad, p.horizon_steps, p.dt_s)
    start, path = sample_unseen_humans(*args, np.random.default_rng(seed), compiled_transform=True)
    # The same cells and draws, in sample_unseen_humans's order, walked by the numpy reference.
    reach_cells = p.human_top_speed_mps * p.horizon_steps * p.dt_s / res
    rows, cols, near_rows, near_cols = unseen_in_reach(local.visible, local.occupied, local.unknown, reach_cells)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, rows.size, size=p.psi_samples)
    jitter = rng.uniform(-0.5, 0.5, size=(p.psi_samples, 2))
    toward = rng.random(p.psi_samples) < 0.5
    turn = rng.uniform(-p.psi_spread_rad, p.psi_spread_rad, size=p.psi_samples)
    fraction = rng.uniform(p.psi_min_speed_fraction, 1.0, size=p.psi_samples)
    cells = (rows[pick], cols[pick], near_rows[pick], near_cols[pick])
    start_np, path_np = _psi_walks(
        local, eye, cells, jitter, toward, turn, fraction, p.human_top_speed_mps, p.horizon_steps, p.dt_s,
        compiled=False,
    )
    g = local.grid
    start_fast, path_fast = fast_risk.psi_walks(
        *cells, jitter, toward, turn, fraction, np.asarray(eye, dtype=float), g.origin_x_m, g.origin_y_m, res,
        p.human_top_speed_mps, p.dt_s, p.horizon_steps, local.clearance_m,
    )
    np.testing.assert_array_equal(start, start_fast)
    np.testing.assert_array_equal(path, path_fast)
    assert path.shape == (p.psi_samples, p.horizon_steps, 2)
    np.testing.assert_array_equal(start, start_np)
    np.testing.assert_allclose(path, path_np, rtol=0.0, atol=1e-12)  # numpy's arctan2 is not libm's to the bit


@pytest.mark.parametrize("seed", range(40))
def test_the_unseen_cells_in_reach_are_those_of_the_plain_transform(seed: int) -> None:
    """The fused pass selects the same cells, in ``np.nonzero``'s order, each with a seen free cell as near."""
    from planner.risk import unseen_in_reach

    rng = np.random.default_rng(seed)
    rows, cols = (int(n) for n in rng.integers(2, 80, size=2))
    visible = rng.random((rows, cols)) < rng.uniform(0.05, 0.95)
    occupied = rng.random((rows, cols)) < 0.2
    seen = int(rng.integers(rows)), int(rng.integers(cols))
    visible[seen], occupied[seen] = True, False  # one seen free cell at least (none: the case below)
    unknown = ~visible & ~occupied
    reach_cells = float(rng.uniform(1.0, 40.0))
    row, col, near_row, near_col = unseen_in_reach(visible, occupied, unknown, reach_cells)
    seen_free = visible & ~occupied
    d2, ref_near_row, ref_near_col = nearest_cells(seen_free)
    ref_row, ref_col = np.nonzero(unknown & (d2 <= reach_cells**2))
    np.testing.assert_array_equal(row, ref_row)
    np.testing.assert_array_equal(col, ref_col)
    assert seen_free[near_row, near_col].all()
    np.testing.assert_array_equal((near_row - row) ** 2 + (near_col - col) ** 2, d2[row, col])
    # The same nearest cell as the float envelope's, ties included (the fused pass compares fractions).
    np.testing.assert_array_equal(near_row, ref_near_row[row, col])
    np.testing.assert_array_equal(near_col, ref_near_col[row, col])
    none = unseen_in_reach(visible, np.ones_like(occupied), unknown, reach_cells)
    assert all(a.size == 0 for a in none)


def _scipy_unseen_in_reach_m(
    visible: np.ndarray, occupied: np.ndarray, unknown: np.ndarray, res: float, reach_m: float
) -> tuple[np.ndarray, ...]:
    """What the numpy reference of ``sample_unseen_humans`` reads from scipy's transform."""
    dist_m, nearest = ndimage.distance_transform_edt(~(visible & ~occupied), sampling=res, return_indices=True)
    row, col = np.nonzero(unknown & (dist_m <= reach_m))
    return row, col, nearest[0][row, col], nearest[1][row, col]


def _layouts(rng: np.random.Generator) -> list[np.ndarray]:
    """Seen cells scattered, in blocks, a few points, and lattices (equally near seen cells everywhere)."""
    out = []
    for kind in range(4):
        rows, cols = (int(n) for n in rng.integers(4, 70, size=2))
        if kind == 0:
            visible = rng.random((rows, cols)) < rng.uniform(0.01, 0.6)
        elif kind == 1:
            visible = np.zeros((rows, cols), dtype=bool)
            for _ in range(int(rng.integers(1, 5))):
                r0, c0 = int(rng.integers(rows)), int(rng.integers(cols))
                visible[r0:r0 + int(rng.integers(1, 20)), c0:c0 + int(rng.integers(1, 30))] = True
        elif kind == 2:
            visible = np.zeros((rows, cols), dtype=bool)
            visible.flat[rng.integers(0, rows * cols, size=int(rng.integers(1, 6)))] = True
        else:
            visible = np.zeros((rows, cols), dtype=bool)
            step_r, step_c = (int(n) for n in rng.integers(2, 9, size=2))
            visible[int(rng.integers(step_r))::step_r, int(rng.integers(step_c))::step_c] = True
        out.append(visible)
    return out


def test_the_compiled_reach_is_scipys_transform_cell_for_cell_and_tie_for_tie() -> None:
    """``planner.fast.risk.unseen_in_reach_m``: the cells, their order and each one's nearest seen cell,
    ties included, as scipy's transform in metres gives them (peek's fast path of Psi relies on it)."""
    from planner.fast import risk as fast_risk

    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(40):
        for visible in _layouts(rng):
            occupied = rng.random(visible.shape) < 0.1
            occupied[visible] &= rng.random(int(visible.sum())) < 0.5
            unknown = ~visible & ~occupied if rng.random() < 0.5 else rng.random(visible.shape) < 0.5
            res = float(rng.choice([0.05, 0.1, 0.025, 0.07]))
            # The reach at random, and exactly at a distance some pairs of cells are apart (5 cells).
            for reach_m in (float(rng.uniform(0.0, 3.0)), float(np.hypot(3 * res, 4 * res))):
                got = fast_risk.unseen_in_reach_m(visible, occupied, unknown, res, reach_m)
                if not (visible & ~occupied).any():
                    assert all(a.size == 0 for a in got)
                    continue
                want = _scipy_unseen_in_reach_m(visible, occupied, unknown, res, reach_m)
                for a, b in zip(got, want, strict=True):
                    np.testing.assert_array_equal(a, b)
                compared += int(want[0].size)
    assert compared > 10_000


def test_peeks_psi_on_the_fast_path_are_the_numpy_references_to_the_bit() -> None:
    """``sample_unseen_humans`` (peek's transform, not the guard's) on both backends, same draws."""
    from bench.scenes import standard_scene
    from planner.fast import base as kernels
    from planner.risk import sample_unseen_humans

    planner = make_peek_planner()
    for seed in range(4):
        ctx = planner.build_context(standard_scene(20, np.random.default_rng(seed), 0.1 * seed))
        p = ctx.params
        args = (ctx.local, ctx.states[0, 0, :2], p.psi_samples, p.human_top_speed_mps, p.psi_min_speed_fraction,
                p.psi_spread_rad, p.horizon_steps, p.dt_s)
        fast_start, fast_path = sample_unseen_humans(*args, np.random.default_rng(seed))
        with kernels.backend("numpy"):
            ref_start, ref_path = sample_unseen_humans(*args, np.random.default_rng(seed))
        assert fast_path.shape == (p.psi_samples, p.horizon_steps, 2)
        np.testing.assert_array_equal(fast_start, ref_start)
        np.testing.assert_array_equal(fast_path, ref_path)
