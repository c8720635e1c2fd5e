"""Compiled loops of ``planner.mapping``: the costmap's hit filter, the track discs, the frontier's
gradient and the static collision lookup.

Each does the same float64 operations in the same order as the numpy
reference beside it in ``planner.mapping`` (so the same values;
``tests/planner/test_fast_path.py``):

- ``far_from_all``: the laser hits no track explains (``unexplained_laser``),
  one hit at a time, stopping at the first track that explains it;
- ``new_hit_cells``: those hits' cells that ``build_costmap`` adds, in one loop;
- ``disc_mask``: the cells within a radius of each tracked human (``track_disc_mask``);
- ``frontier_gradient``: the Sobel gradient of the unseen-cell indicator at the
  frontier cells only (``_frontier``);
- ``static_collision_prob``: the worst costmap value along each trajectory.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _static_max(xy, cost, ox, oy, res):  # type: ignore[no-untyped-def]
        n, t_steps = xy.shape[0], xy.shape[1]
        rows, cols = cost.shape
        out = np.empty(n)
        for a in range(n):
            best = -np.inf
            for t in range(t_steps):
                col = int(np.floor((xy[a, t, 0] - ox) / res))
                row = int(np.floor((xy[a, t, 1] - oy) / res))
                v = cost[row, col] if (row >= 0 and row < rows and col >= 0 and col < cols) else 1.0
                best = max(best, v)
            out[a] = best
        return out

    @numba.njit(cache=True, nogil=True)
    def _disc_mask(xs, ys, px, py, radius, mask):  # type: ignore[no-untyped-def]
        for k in range(px.size):
            r = radius[k]
            c0, c1 = np.searchsorted(xs, px[k] - r), np.searchsorted(xs, px[k] + r)
            r0, r1 = np.searchsorted(ys, py[k] - r), np.searchsorted(ys, py[k] + r)
            for i in range(r0, r1):
                dy = ys[i] - py[k]
                for j in range(c0, c1):
                    dx = xs[j] - px[k]
                    if dx * dx + dy * dy <= r * r:
                        mask[i, j] = True
        return mask

    @numba.njit(cache=True, nogil=True)
    def _frontier_gradient(unknown, rows, cols):  # type: ignore[no-untyped-def]
        n_rows, n_cols = unknown.shape
        out = np.zeros((rows.size, 2))
        for k in range(rows.size):
            r, c = rows[k], cols[k]
            g_col = 0.0
            g_row = 0.0
            for d in range(-1, 2):
                w = 2.0 if d == 0 else 1.0
                rr = min(max(r + d, 0), n_rows - 1)
                cc = min(max(c + d, 0), n_cols - 1)
                right, left = min(c + 1, n_cols - 1), max(c - 1, 0)
                down, up = min(r + 1, n_rows - 1), max(r - 1, 0)
                g_col += w * (unknown[rr, right] - unknown[rr, left])
                g_row += w * (unknown[down, cc] - unknown[up, cc])
            out[k, 0] = g_col
            out[k, 1] = g_row
        return out
    @numba.njit(cache=True, nogil=True)
    def _far_from_all(points, centres, radius2):  # type: ignore[no-untyped-def]
        out = np.empty(points.shape[0], dtype=np.bool_)
        for i in range(points.shape[0]):
            far = True
            for k in range(centres.shape[0]):
                dx = points[i, 0] - centres[k, 0]
                dy = points[i, 1] - centres[k, 1]
                if not dx * dx + dy * dy > radius2[k]:
                    far = False
                    break
            out[i] = far
        return out

    @numba.njit(cache=True, nogil=True)
    def _new_hit_cells(points, centres, radius2, ox, oy, res, occupied, clearance, use_clearance, min_clearance):  # type: ignore[no-untyped-def]
        rows, cols = occupied.shape
        out_row = np.empty(points.shape[0], dtype=np.int64)
        out_col = np.empty(points.shape[0], dtype=np.int64)
        n = 0
        for i in range(points.shape[0]):
            px = points[i, 0]
            py = points[i, 1]
            far = True
            for k in range(centres.shape[0]):
                dx = px - centres[k, 0]
                dy = py - centres[k, 1]
                if not dx * dx + dy * dy > radius2[k]:
                    far = False
                    break
            if not far:
                continue
            # GridSpec.world_to_cell and contains, compared as floats (NaN and overflow: outside).
            fc = np.floor((px - ox) / res)
            fr = np.floor((py - oy) / res)
            if not (fr >= 0.0 and fr < rows and fc >= 0.0 and fc < cols):
                continue
            r = int(fr)
            c = int(fc)
            if occupied[r, c]:
                continue
            if use_clearance and not clearance[r, c] > min_clearance:
                continue
            out_row[n] = r
            out_col[n] = c
            n += 1
        return out_row[:n], out_col[:n]


def static_collision_prob(xy_W: np.ndarray, cost: np.ndarray, origin_x_m: float, origin_y_m: float,
                          resolution_m: float) -> np.ndarray:
    """``planner.mapping.static_collision_prob`` by the compiled loop: ``(N,)`` worst cost along each
    ``(N, T, 2)`` trajectory, 1 outside the window."""
    return _static_max(  # type: ignore[no-any-return]
        np.asarray(xy_W, dtype=float), np.ascontiguousarray(cost, dtype=float),  # a strided view is read in place
        float(origin_x_m), float(origin_y_m), float(resolution_m),
    )


def disc_mask(xs: np.ndarray, ys: np.ndarray, centre_W: np.ndarray, radius_m: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Set the cells of ``mask (rows, cols)`` (centres ``xs (cols,)``, ``ys (rows,)``) within ``radius_m (K,)``
    of ``centre_W (K, 2)``: ``planner.mapping.track_disc_mask``'s loop, compiled."""
    return _disc_mask(  # type: ignore[no-any-return]
        xs, ys, np.ascontiguousarray(centre_W[:, 0], dtype=float), np.ascontiguousarray(centre_W[:, 1], dtype=float),
        np.asarray(radius_m, dtype=float), mask,
    )


def frontier_gradient(unknown: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``(F, 2)`` the Sobel gradient ``(d/dcol, d/drow)`` of the 0/1 ``unknown`` indicator at the cells
    ``(rows, cols)``, borders repeated: ``scipy.ndimage.sobel(..., mode="nearest")`` at those cells only
    (small integers, exact in any order, so the same values)."""
    return _frontier_gradient(np.ascontiguousarray(unknown, dtype=np.float64), rows, cols)  # type: ignore[no-any-return]


def far_from_all(points_W: np.ndarray, centres_W: np.ndarray, radius2_m2: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: ``planner.mapping.unexplained_laser``'s test, each point farther than its radius
    from every centre (``|p - c|^2 > r^2``, the same float64 squares and sum)."""
    return _far_from_all(  # type: ignore[no-any-return]
        np.ascontiguousarray(points_W, dtype=float), np.ascontiguousarray(centres_W, dtype=float),
        np.ascontiguousarray(radius2_m2, dtype=float),
    )


def new_hit_cells(
    points_W: np.ndarray, centres_W: np.ndarray, radius2_m2: np.ndarray, origin_x_m: float, origin_y_m: float,
    resolution_m: float, occupied: np.ndarray, clearance_m: np.ndarray | None, min_clearance_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(row, col)`` of the laser hits ``planner.mapping.build_costmap`` adds to ``occupied``, in one loop.

    The same tests, hit by hit, as ``unexplained_laser`` (farther than its radius from every centre,
    ``|p - c|^2 > r^2``), ``GridSpec.contains`` and ``world_to_cell`` (``floor((x - origin) / res)``),
    then: the cell is free in ``occupied`` and, with ``clearance_m``, its clearance is above
    ``min_clearance_m``. Cells may repeat.
    """
    use_clearance = clearance_m is not None
    clearance = np.ascontiguousarray(clearance_m, dtype=float) if clearance_m is not None else np.zeros((1, 1))
    return _new_hit_cells(  # type: ignore[no-any-return]
        np.ascontiguousarray(points_W, dtype=float), np.ascontiguousarray(centres_W, dtype=float),
        np.ascontiguousarray(radius2_m2, dtype=float), float(origin_x_m), float(origin_y_m), float(resolution_m),
        np.ascontiguousarray(occupied, dtype=np.bool_), clearance, use_clearance, float(min_clearance_m),
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) the hit filter, which a scene without laser hits never runs."""
    new_hit_cells(np.zeros((1, 2)), np.zeros((0, 2)), np.zeros(0), 0.0, 0.0, 1.0,
                  np.zeros((1, 1), dtype=bool), np.ones((1, 1)), 0.5)
