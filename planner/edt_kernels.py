"""Compiled exact Euclidean distance transform with nearest-cell indices (Felzenszwalb & Huttenlocher).

The visibility-aware rho of Sharma & How, "Look Before You Leap" (§IV) draws
its hypothetical humans in unseen free cells from which a walker reaches the
seen region within the horizon, each aimed at its nearest seen free cell
(``planner.risk.sample_unseen_humans``). That needs, for every cell of the
window, the distance to the nearest seen free cell and which cell it is:
scipy's ``distance_transform_edt(..., return_indices=True)``, about 0.5 ms on
the guard's 70 x 281 window. ``nearest_cells`` computes the same exact
distance in two compiled passes (Felzenszwalb and Huttenlocher, "Distance
Transforms of Sampled Functions", Theory of Computing 2012): a 1-D scan down
every column, then the lower envelope of parabolas along every row.

Same distances as scipy's (both exact); where two seen cells are equally near,
the nearest cell reported may be the other one (the tie is broken by the
envelope's order, not scipy's). The ``distilled`` planner's guard uses this;
peek keeps scipy's, so its Psi are unchanged.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from planner.pair_kernels import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _nearest_compiled(target):  # type: ignore[no-untyped-def]
        rows, cols = target.shape
        big = rows + cols + 1
        # Pass 1, down and up every column (row by row, in memory order): the nearest target row.
        col_gap = np.empty((rows, cols), dtype=np.int64)
        col_row = np.empty((rows, cols), dtype=np.int64)
        last = np.full(cols, -1, dtype=np.int64)
        for i in range(rows):
            for j in range(cols):
                if target[i, j]:
                    last[j] = i
                if last[j] >= 0:
                    col_gap[i, j] = i - last[j]
                    col_row[i, j] = last[j]
                else:
                    col_gap[i, j] = big
                    col_row[i, j] = -1
        last[:] = -1
        for i in range(rows - 1, -1, -1):
            for j in range(cols):
                if target[i, j]:
                    last[j] = i
                if last[j] >= 0 and last[j] - i < col_gap[i, j]:
                    col_gap[i, j] = last[j] - i
                    col_row[i, j] = last[j]
        # Pass 2, along every row: the lower envelope of the parabolas (j - q)^2 + gap(q)^2.
        d2 = np.empty((rows, cols), dtype=np.int64)
        near_row = np.empty((rows, cols), dtype=np.int64)
        near_col = np.empty((rows, cols), dtype=np.int64)
        v = np.empty(cols, dtype=np.int64)  # columns of the envelope's parabolas
        z = np.empty(cols + 1)  # where each takes over
        f = np.empty(cols)  # gap(q)^2 + q^2
        for i in range(rows):
            k = -1
            for q in range(cols):
                g = col_gap[i, q]
                if g >= big:
                    continue
                fq = float(g * g + q * q)
                f[q] = fq
                s = -np.inf
                while k >= 0:
                    s = (fq - f[v[k]]) / (2.0 * (q - v[k]))
                    if s <= z[k]:
                        k -= 1
                        s = -np.inf
                    else:
                        break
                k += 1
                v[k] = q
                z[k] = s
                z[k + 1] = np.inf
            if k < 0:  # not reached: every row sees the targets of some column
                for j in range(cols):
                    d2[i, j] = -1
                    near_row[i, j] = -1
                    near_col[i, j] = -1
                continue
            m = 0
            for j in range(cols):
                while z[m + 1] < j:
                    m += 1
                p = v[m]
                g = col_gap[i, p]
                d2[i, j] = (j - p) * (j - p) + g * g
                near_row[i, j] = col_row[i, p]
                near_col[i, j] = p
        return d2, near_row, near_col


    @numba.njit(cache=True, nogil=True)
    def _unseen_in_reach_compiled(visible, occupied, unknown, reach2_cells):  # type: ignore[no-untyped-def]
        """``nearest_cells`` of the seen free cells fused with the selection of the unknown cells in
        reach: one column scan each way (signed row offsets, int32; the first also counts each row's
        unknown cells), then per row the envelope, evaluated only at the unknown cells.

        The envelope's breakpoints are kept as exact fractions ``num / den`` (``den > 0``; ``den = 0``
        stands for -inf, +inf by the sign of ``num``) and compared by cross-multiplying in int64:
        the comparisons of ``_nearest_compiled``'s float quotients, without a division (on windows
        of up to some thousand cells a side the quotients compare as the fractions do: distinct
        ones differ by more than float64 rounding, equal ones round alike)."""
        rows, cols = visible.shape
        big = rows + cols + 1
        delta = np.empty((rows, cols), dtype=np.int32)  # row offset to the column's nearest target
        last = np.full(cols, -1, dtype=np.int64)
        row_unknown = np.zeros(rows, dtype=np.int64)
        any_seen = False
        for i in range(rows):
            n = 0
            for j in range(cols):
                if visible[i, j] and not occupied[i, j]:
                    last[j] = i
                    any_seen = True
                delta[i, j] = last[j] - i if last[j] >= 0 else big
                n += unknown[i, j]
            row_unknown[i] = n
        none = np.zeros(0, dtype=np.int64)
        if not any_seen:
            return none, none, none, none
        last[:] = -1
        for i in range(rows - 1, -1, -1):
            for j in range(cols):
                if visible[i, j] and not occupied[i, j]:
                    last[j] = i
                if last[j] >= 0 and last[j] - i < abs(delta[i, j]):
                    delta[i, j] = last[j] - i
        n_unknown = row_unknown.sum()
        out_row = np.empty(n_unknown, dtype=np.int64)
        out_col = np.empty(n_unknown, dtype=np.int64)
        out_near_row = np.empty(n_unknown, dtype=np.int64)
        out_near_col = np.empty(n_unknown, dtype=np.int64)
        v = np.empty(cols, dtype=np.int64)
        z_num = np.empty(cols + 1, dtype=np.int64)
        z_den = np.empty(cols + 1, dtype=np.int64)
        f = np.empty(cols, dtype=np.int64)
        count = 0
        for i in range(rows):
            if row_unknown[i] == 0:
                continue
            k = -1
            for q in range(cols):
                g = abs(delta[i, q])
                if g >= big:
                    continue
                fq = g * g + q * q
                f[q] = fq
                s_num, s_den = -1, 0  # -inf
                while k >= 0:
                    s_num = fq - f[v[k]]
                    s_den = 2 * (q - v[k])
                    if z_den[k] != 0 and s_num * z_den[k] <= z_num[k] * s_den:  # s <= z[k] (z[k] > -inf)
                        k -= 1
                        s_num, s_den = -1, 0
                    else:
                        break
                k += 1
                v[k] = q
                z_num[k], z_den[k] = s_num, s_den
                z_num[k + 1], z_den[k + 1] = 1, 0  # +inf
            m = 0
            for j in range(cols):
                if not unknown[i, j]:
                    continue
                while z_den[m + 1] != 0 and z_num[m + 1] < j * z_den[m + 1]:  # z[m + 1] < j
                    m += 1
                p = v[m]
                g = delta[i, p]
                d2 = (j - p) * (j - p) + g * g
                if d2 <= reach2_cells:
                    out_row[count] = i
                    out_col[count] = j
                    out_near_row[count] = i + g
                    out_near_col[count] = p
                    count += 1
        return out_row[:count], out_col[:count], out_near_row[:count], out_near_col[:count]


def nearest_cells(target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared distance [cells^2] to the nearest ``True`` cell of ``target``, and that cell.

    Args:
        target: ``(rows, cols)`` bool.

    Returns:
        ``(d2, row, col)``, each ``(rows, cols)`` int64; -1 everywhere when ``target`` has no
        ``True`` cell. Without numba, scipy's transform (its ties).
    """
    target = np.ascontiguousarray(target, dtype=np.bool_)
    if not target.any():
        full = np.full(target.shape, -1, dtype=np.int64)
        return full, full.copy(), full.copy()
    if numba is None:
        _, (row, col) = ndimage.distance_transform_edt(~target, return_indices=True)
        r_idx, c_idx = np.indices(target.shape)
        return (row - r_idx) ** 2 + (col - c_idx) ** 2, row, col
    d2, row, col = _nearest_compiled(target)
    return d2, row, col


def unseen_in_reach(
    visible: np.ndarray, occupied: np.ndarray, unknown: np.ndarray, reach_cells: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unknown cells within ``reach_cells`` of a seen free cell, and that nearest seen free cell.

    Args:
        visible, occupied, unknown: ``(rows, cols)`` bool layers of a ``planner.mapping.LocalMap``.
        reach_cells: the reach [cells]; a cell is in reach when its squared distance [cells^2]
            is at most ``reach_cells ** 2``.

    Returns:
        ``(row, col, near_row, near_col)``, each ``(K,)`` int64, in ``np.nonzero``'s (row-major)
        order; empty when no cell is seen and free.
    """
    if numba is None:
        seen_free = visible & ~occupied
        if not seen_free.any():
            none = np.zeros(0, dtype=np.int64)
            return none, none, none, none
        d2, near_row, near_col = nearest_cells(seen_free)
        row, col = np.nonzero(unknown & (d2 <= reach_cells**2))
        return row, col, near_row[row, col], near_col[row, col]
    out = _unseen_in_reach_compiled(
        np.ascontiguousarray(visible, dtype=np.bool_),
        np.ascontiguousarray(occupied, dtype=np.bool_),
        np.ascontiguousarray(unknown, dtype=np.bool_),
        float(reach_cells) ** 2,
    )
    return out[0], out[1], out[2], out[3]


def warm_up() -> None:
    """Compile (or load from numba's cache) the transform now, not in the first guarded tick."""
    nearest_cells(np.eye(3, dtype=bool))
    layer = np.eye(3, dtype=bool)
    unseen_in_reach(layer, ~layer, ~layer, 2.0)
