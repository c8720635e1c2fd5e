"""Compiled loops of ``planner.risk``: the hidden Psi's draw and walk.

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV):

- ``free_run_m``: the sphere tracing of ``planner.risk.free_run_m``, one
  walker at a time instead of one stride of all walkers at a time.
- ``psi_walks``: the walk of the visibility-aware rho's hypothetical humans
  (``planner.risk.sample_unseen_humans``, the ``distilled`` guard's draw):
  once the random draws are made (in numpy, in the reference's order), the
  same float64 arithmetic per walker, the wall stop included. numba's atan2,
  cos and sin are libm's, as numpy's are on this machine.
- ``nearest_cells`` and ``unseen_in_reach``: the exact Euclidean distance
  transform with nearest-cell indices (Felzenszwalb & Huttenlocher, "Distance
  Transforms of Sampled Functions", Theory of Computing 2012) in two passes: a
  1-D scan down every column, then the lower envelope of parabolas along every
  row. Same distances as scipy's ``distance_transform_edt`` (both exact);
  where two seen cells are equally near, the nearest cell reported may be the
  other one (the envelope's order, not scipy's). The guard uses these.
- ``unseen_in_reach_m`` and ``straight_walks``: peek's Psi on the fast path,
  to the bit those of the numpy reference (scipy's transform in metres and the
  numpy walk): the Voronoi feature transform of Maurer, Qi & Raghavan (IEEE
  PAMI 2003) with scipy's float64 arithmetic and its order of ties, and the
  walk's (P, T) part after the heading's trigonometry, which stays numpy's.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _free_run(start, unit, clearance, ox, oy, res, rows, cols, limit, max_strides):  # type: ignore[no-untyped-def]
        p = start.shape[0]
        stop_m = 1.5 * res
        out = np.zeros(p)
        for i in range(p):
            s = 0.0
            for _ in range(max_strides):
                px = start[i, 0] + unit[i, 0] * s
                py = start[i, 1] + unit[i, 1] * s
                col = int(np.floor((px - ox) / res))
                row = int(np.floor((py - oy) / res))
                gap = 0.0
                if row >= 0 and row < rows and col >= 0 and col < cols:
                    gap = clearance[row, col] - stop_m
                if gap <= 0.25 * res:
                    break
                s = min(s + gap, limit)
                if s >= limit:
                    break
            out[i] = s
        return out


    @numba.njit(cache=True, nogil=True)
    def _psi_walks(  # type: ignore[no-untyped-def]
        start_row, start_col, near_row, near_col, jitter, toward, turn, speed_fraction,
        eye_x, eye_y, ox, oy, res, top_speed, dt, horizon_steps, clearance, max_strides,
    ):
        p = start_row.size
        start = np.empty((p, 2))
        unit = np.empty((p, 2))
        speed = np.empty(p)
        t_end = dt * horizon_steps
        limit = -np.inf
        for i in range(p):
            sx = (ox + (start_col[i] + 0.5) * res) + jitter[i, 0] * res
            sy = (oy + (start_row[i] + 0.5) * res) + jitter[i, 1] * res
            start[i, 0], start[i, 1] = sx, sy
            if toward[i]:
                ax, ay = eye_x - sx, eye_y - sy
            else:
                ax = (ox + (near_col[i] + 0.5) * res) - sx
                ay = (oy + (near_row[i] + 0.5) * res) - sy
            heading = np.arctan2(ay, ax) + turn[i]
            v = top_speed * speed_fraction[i]
            speed[i] = v
            norm = max(v, 1e-9)
            unit[i, 0] = (np.cos(heading) * v) / norm
            unit[i, 1] = (np.sin(heading) * v) / norm
            limit = max(limit, v * t_end)
        rows, cols = clearance.shape
        free_m = _free_run(start, unit, clearance, ox, oy, res, rows, cols, limit, max_strides)
        path = np.empty((p, horizon_steps, 2))
        for i in range(p):
            for t in range(horizon_steps):
                travel = min(speed[i] * (dt * (t + 1)), free_m[i])
                path[i, t, 0] = start[i, 0] + unit[i, 0] * travel
                path[i, t, 1] = start[i, 1] + unit[i, 1] * travel
        return start, path


    @numba.njit(cache=True, nogil=True)
    def _straight_walks(start, unit, speed, dt, horizon_steps, clearance, ox, oy, res, max_strides):  # type: ignore[no-untyped-def]
        p = start.shape[0]
        limit = -np.inf
        for i in range(p):
            limit = max(limit, speed[i] * (dt * horizon_steps))
        rows, cols = clearance.shape
        free_m = _free_run(start, unit, clearance, ox, oy, res, rows, cols, limit, max_strides)
        path = np.empty((p, horizon_steps, 2))
        for i in range(p):
            for t in range(horizon_steps):
                travel = min(speed[i] * (dt * (t + 1)), free_m[i])
                path[i, t, 0] = start[i, 0] + unit[i, 0] * travel
                path[i, t, 1] = start[i, 1] + unit[i, 1] * travel
        return path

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
    def _column_nearest(visible, occupied, unknown, big):  # type: ignore[no-untyped-def]
        """Down and up every column (row by row, in memory order): the signed row offset to the
        column's nearest seen free cell (``big`` for none; the upper one on a tie), each row's
        count of unknown cells, and whether any cell is seen and free."""
        rows, cols = visible.shape
        delta = np.empty((rows, cols), dtype=np.int32)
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
        last[:] = -1
        for i in range(rows - 1, -1, -1):
            for j in range(cols):
                if visible[i, j] and not occupied[i, j]:
                    last[j] = i
                if last[j] >= 0 and last[j] - i < abs(delta[i, j]):
                    delta[i, j] = last[j] - i
        return delta, row_unknown, any_seen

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
        delta, row_unknown, any_seen = _column_nearest(visible, occupied, unknown, big)
        none = np.zeros(0, dtype=np.int64)
        if not any_seen:
            return none, none, none, none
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

    @numba.njit(cache=True, nogil=True)
    def _unseen_in_reach_voronoi(visible, occupied, unknown, res, reach_m):  # type: ignore[no-untyped-def]
        """The unknown cells within ``reach_m`` of a seen free cell and that cell, by the Voronoi
        feature transform of Maurer, Qi & Raghavan ("A Linear Time Algorithm for Computing Exact
        Euclidean Distance Transforms of Binary Images in Arbitrary Dimensions", IEEE PAMI 2003),
        in float64 metres as scipy's ``distance_transform_edt(..., sampling=res)`` computes it, so
        that equally near seen cells resolve alike: axis 0 first (every column's nearest target
        row, the lower row on a tie), then along every row the stack of the columns whose targets
        can be nearest (a column is dropped only when the test is strictly positive), read left to
        right, moving on only to a strictly nearer one."""
        rows, cols = visible.shape
        # Axis 0: per column, the nearest seen free row (the lower row on a tie), as a signed offset.
        big = rows + cols + 1
        delta, row_unknown, any_seen = _column_nearest(visible, occupied, unknown, big)
        none = np.zeros(0, dtype=np.int64)
        if not any_seen:
            return none, none, none, none
        n_unknown = row_unknown.sum()
        out_row = np.empty(n_unknown, dtype=np.int64)
        out_col = np.empty(n_unknown, dtype=np.int64)
        out_near_row = np.empty(n_unknown, dtype=np.int64)
        out_near_col = np.empty(n_unknown, dtype=np.int64)
        stack = np.empty(cols, dtype=np.int64)
        count = 0
        for i in range(rows):
            if row_unknown[i] == 0:
                continue
            top = -1
            for q in range(cols):
                dq = delta[i, q]
                if dq >= big:
                    continue
                tw = float(dq) * res
                w2 = tw * tw
                fq = float(q)
                while top >= 1:
                    v, u = stack[top], stack[top - 1]
                    fv = float(v)
                    a = (fv - float(u)) * res
                    b = (fq - fv) * res
                    c = a + b
                    tu = float(delta[i, u]) * res
                    tv = float(delta[i, v]) * res
                    u2 = tu * tu
                    v2 = tv * tv
                    if c * v2 - b * u2 - a * w2 - a * b * c <= 0.0:
                        break
                    top -= 1
                top += 1
                stack[top] = q
            if top < 0:
                continue
            m = 0
            for j in range(cols):
                p = stack[m]
                t0 = float(delta[i, p]) * res
                t1 = (p - float(j)) * res
                d1 = t0 * t0 + t1 * t1
                while m < top:
                    p2 = stack[m + 1]
                    t0 = float(delta[i, p2]) * res
                    t1 = (p2 - float(j)) * res
                    d2 = t0 * t0 + t1 * t1
                    if d1 <= d2:
                        break
                    d1 = d2
                    m += 1
                if unknown[i, j] and np.sqrt(d1) <= reach_m:
                    out_row[count] = i
                    out_col[count] = j
                    out_near_row[count] = i + delta[i, stack[m]]
                    out_near_col[count] = stack[m]
                    count += 1
        return out_row[:count], out_col[:count], out_near_row[:count], out_near_col[:count]


def free_run_m(
    start_W: np.ndarray, unit_W: np.ndarray, clearance_m: np.ndarray,
    origin_x_m: float, origin_y_m: float, resolution_m: float, limit_m: float, max_strides: int,
) -> np.ndarray:
    """``planner.risk.free_run_m`` by the compiled loop."""
    rows, cols = clearance_m.shape
    return _free_run(  # type: ignore[no-any-return]
        np.ascontiguousarray(start_W, dtype=float), np.ascontiguousarray(unit_W, dtype=float),
        np.ascontiguousarray(clearance_m, dtype=float), float(origin_x_m), float(origin_y_m),
        float(resolution_m), int(rows), int(cols), float(limit_m), int(max_strides),
    )


def psi_walks(
    start_row: np.ndarray,
    start_col: np.ndarray,
    near_row: np.ndarray,
    near_col: np.ndarray,
    jitter: np.ndarray,
    toward: np.ndarray,
    turn_rad: np.ndarray,
    speed_fraction: np.ndarray,
    eye_W: np.ndarray,
    origin_x_m: float,
    origin_y_m: float,
    resolution_m: float,
    top_speed_mps: float,
    dt_s: float,
    horizon_steps: int,
    clearance_m: np.ndarray,
    max_strides: int = 24,
) -> tuple[np.ndarray, np.ndarray]:
    """``(start (P, 2), path (P, T, 2))`` [m] of walkers from their drawn cells and noise.

    Args:
        start_row, start_col: ``(P,)`` the drawn start cells.
        near_row, near_col: ``(P,)`` each start cell's nearest seen free cell.
        jitter: ``(P, 2)`` the drawn offsets within the cell [cells].
        toward: ``(P,)`` bool, the walker aims at the eye (else at its nearest seen cell).
        turn_rad: ``(P,)`` the drawn heading turn [rad].
        speed_fraction: ``(P,)`` the drawn share of the top speed.
        eye_W: ``(2,)`` [m] the robot's eye.
        origin_x_m, origin_y_m, resolution_m: the window's grid.
        top_speed_mps: hypothetical humans' top speed [m/s].
        dt_s: step [s].
        horizon_steps: T.
        clearance_m: ``(rows, cols)`` [m] the window's clearance (the wall stop).
        max_strides: the sphere tracing's stride limit (``planner.risk.free_run_m``).
    """
    return _psi_walks(  # type: ignore[no-any-return]
        np.ascontiguousarray(start_row, dtype=np.int64), np.ascontiguousarray(start_col, dtype=np.int64),
        np.ascontiguousarray(near_row, dtype=np.int64), np.ascontiguousarray(near_col, dtype=np.int64),
        np.ascontiguousarray(jitter, dtype=np.float64), np.ascontiguousarray(toward, dtype=np.bool_),
        np.ascontiguousarray(turn_rad, dtype=np.float64), np.ascontiguousarray(speed_fraction, dtype=np.float64),
        float(eye_W[0]), float(eye_W[1]), float(origin_x_m), float(origin_y_m), float(resolution_m),
        float(top_speed_mps), float(dt_s), int(horizon_steps),
        np.ascontiguousarray(clearance_m, dtype=np.float64), int(max_strides),
    )


def nearest_cells(target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(d2, row, col)`` of ``planner.risk.nearest_cells`` for a ``target`` with some ``True`` cell."""
    d2, row, col = _nearest_compiled(np.ascontiguousarray(target, dtype=np.bool_))
    return d2, row, col


def unseen_in_reach(
    visible: np.ndarray, occupied: np.ndarray, unknown: np.ndarray, reach_cells: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``planner.risk.unseen_in_reach`` in one compiled loop."""
    out = _unseen_in_reach_compiled(
        np.ascontiguousarray(visible, dtype=np.bool_),
        np.ascontiguousarray(occupied, dtype=np.bool_),
        np.ascontiguousarray(unknown, dtype=np.bool_),
        float(reach_cells) ** 2,
    )
    return out[0], out[1], out[2], out[3]


def unseen_in_reach_m(
    visible: np.ndarray, occupied: np.ndarray, unknown: np.ndarray, resolution_m: float, reach_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unknown cells whose distance [m] to the nearest seen free cell is at most ``reach_m``, and
    that cell: ``(row, col, near_row, near_col)``, each ``(K,)`` int64 in ``np.nonzero``'s order.

    What ``planner.risk.sample_unseen_humans`` reads from scipy's ``distance_transform_edt(~seen_free,
    sampling=resolution_m, return_indices=True)``, cell for cell and tie for tie, in one compiled pass
    (``_unseen_in_reach_voronoi``); empty when no cell is seen and free.
    """
    out = _unseen_in_reach_voronoi(
        np.ascontiguousarray(visible, dtype=np.bool_),
        np.ascontiguousarray(occupied, dtype=np.bool_),
        np.ascontiguousarray(unknown, dtype=np.bool_),
        float(resolution_m),
        float(reach_m),
    )
    return out[0], out[1], out[2], out[3]


def straight_walks(
    start_W: np.ndarray, unit_W: np.ndarray, speed_mps: np.ndarray, dt_s: float, horizon_steps: int,
    clearance_m: np.ndarray, origin_x_m: float, origin_y_m: float, resolution_m: float, max_strides: int = 24,
) -> np.ndarray:
    """``(P, T, 2)`` [m] the numpy reference walk's path (``planner.risk._psi_walks``) from its start,
    heading and speed: constant speed along ``unit_W``, stopped at ``free_run_m``; one compiled loop."""
    return _straight_walks(  # type: ignore[no-any-return]
        np.ascontiguousarray(start_W, dtype=np.float64), np.ascontiguousarray(unit_W, dtype=np.float64),
        np.ascontiguousarray(speed_mps, dtype=np.float64), float(dt_s), int(horizon_steps),
        np.ascontiguousarray(clearance_m, dtype=np.float64), float(origin_x_m), float(origin_y_m),
        float(resolution_m), int(max_strides),
    )
