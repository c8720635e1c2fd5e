"""Compiled per-candidate and per-walker loops of the planning tick (the fast path's non-pair stages).

Stages of the planner of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV) that
are many small numpy operations on ``(N, T)`` arrays, each a loop here that
does the same float64 operations in the same order (so the same values):

- ``rollout_states``: the unicycle's speed and turn-rate ramps and the
  midpoint-rule sums of ``planner.primitives.rollout``, with no temporaries
  (numba's cos and sin are libm's, which numpy's match to the bit on this
  machine: 2 million random angles; the equality test would show otherwise);
- ``goal_cost``: ``planner.critics.goal.goal_cost``, the mean over the horizon
  summed in numpy's pairwise order;
- ``free_run_m``: the sphere tracing of ``planner.risk.free_run_m``, one
  walker at a time instead of one stride of all walkers at a time;
- ``far_from_all``: the laser hits no track explains
  (``planner.mapping.unexplained_laser``), one hit at a time, stopping at the
  first track that explains it.

``planner.pair_kernels.fast()`` selects these; the numpy functions they
mirror stay the reference (``tests/planner/test_fast_path.py``).
"""

from __future__ import annotations

import numpy as np

from planner.pair_kernels import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _pairwise_sum(a, lo, n):  # type: ignore[no-untyped-def]
        """numpy's pairwise summation of ``a[lo:lo + n]`` (n <= 128: eight accumulators, then the tail)."""
        if n < 8:
            res = -0.0
            for i in range(n):
                res += a[lo + i]
            return res
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[lo + i]
            r1 += a[lo + i + 1]
            r2 += a[lo + i + 2]
            r3 += a[lo + i + 3]
            r4 += a[lo + i + 4]
            r5 += a[lo + i + 5]
            r6 += a[lo + i + 6]
            r7 += a[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res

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
    def _goal_cost(xy, gx, gy, gain, linear):  # type: ignore[no-untyped-def]
        n, t_steps = xy.shape[0], xy.shape[1]
        out = np.empty(n)
        row = np.empty(t_steps)
        for a in range(n):
            for t in range(t_steps):
                dx = xy[a, t, 0] - gx
                dy = xy[a, t, 1] - gy
                sq = dx * dx + dy * dy
                row[t] = np.sqrt(sq) if linear else sq
            mean = _pairwise_sum(row, 0, t_steps) / t_steps
            out[a] = gain * mean if linear else mean
        return out

    @numba.njit(cache=True, nogil=True)
    def _ramps(v0, w0, v_targets, w_targets, per, t_steps, dv_up, dv_down, dw, dt):  # type: ignore[no-untyped-def]
        """Speed and turn rate ``(N, T+1)`` of ``rollout``: ramps to each primitive's targets."""
        n, segments = v_targets.shape
        v = np.empty((n, t_steps + 1))
        w = np.empty((n, t_steps + 1))
        for a in range(n):
            v[a, 0] = v0
            w[a, 0] = w0
            for k in range(segments):
                lo = k * per
                hi = t_steps if k == segments - 1 else min(lo + per, t_steps)
                if lo >= hi:
                    break
                sv, tv = v[a, lo], v_targets[a, k]
                sw, tw = w[a, lo], w_targets[a, k]
                for j in range(1, hi - lo + 1):
                    jf = float(j)
                    v[a, lo + j] = min(tv, sv + dv_up * jf) if tv >= sv else max(tv, sv - dv_down * jf)
                    w[a, lo + j] = min(tw, sw + dw * jf) if tw >= sw else max(tw, sw - dw * jf)
        return v, w

    @numba.njit(cache=True, nogil=True)
    def _integrate(x0, y0, th0, v, w, dt, out):  # type: ignore[no-untyped-def]
        """Heading, position (midpoint rule, cumulative sums in order) and the rows of ``out``."""
        n, t_steps = v.shape[0], v.shape[1] - 1
        for a in range(n):
            out[a, 0, 0] = x0
            out[a, 0, 1] = y0
            turned = 0.0
            sx = 0.0
            sy = 0.0
            th_prev = th0
            out[a, 0, 2] = th0
            for t in range(t_steps):
                turned += 0.5 * (w[a, t] + w[a, t + 1]) * dt
                th = th0 + turned
                th_mid = 0.5 * (th_prev + th)
                step = 0.5 * (v[a, t] + v[a, t + 1]) * dt
                sx += step * np.cos(th_mid)
                sy += step * np.sin(th_mid)
                out[a, t + 1, 0] = x0 + sx
                out[a, t + 1, 1] = y0 + sy
                out[a, t + 1, 2] = th
                th_prev = th
            for t in range(t_steps + 1):
                out[a, t, 3] = v[a, t]
                out[a, t, 4] = w[a, t]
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


#: Longest horizon whose mean ``goal_cost`` sums as numpy does (one pairwise block).
GOAL_MAX_STEPS = 128


def static_collision_prob(xy_W: np.ndarray, cost: np.ndarray, origin_x_m: float, origin_y_m: float,
                          resolution_m: float) -> np.ndarray:
    """``planner.mapping.static_collision_prob`` by the compiled loop: ``(N,)`` worst cost along each
    ``(N, T, 2)`` trajectory, 1 outside the window."""
    return _static_max(  # type: ignore[no-any-return]
        np.ascontiguousarray(xy_W, dtype=float), np.ascontiguousarray(cost, dtype=float),
        float(origin_x_m), float(origin_y_m), float(resolution_m),
    )


def disc_mask(xs: np.ndarray, ys: np.ndarray, centre_W: np.ndarray, radius_m: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Set the cells of ``mask (rows, cols)`` (centres ``xs (cols,)``, ``ys (rows,)``) within ``radius_m (K,)``
    of ``centre_W (K, 2)``: ``planner.mapping._track_disc_mask``'s loop, compiled."""
    return _disc_mask(  # type: ignore[no-any-return]
        xs, ys, np.ascontiguousarray(centre_W[:, 0], dtype=float), np.ascontiguousarray(centre_W[:, 1], dtype=float),
        np.asarray(radius_m, dtype=float), mask,
    )


def frontier_gradient(unknown: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``(F, 2)`` the Sobel gradient ``(d/dcol, d/drow)`` of the 0/1 ``unknown`` indicator at the cells
    ``(rows, cols)``, borders repeated: ``scipy.ndimage.sobel(..., mode="nearest")`` at those cells only
    (small integers, exact in any order, so the same values)."""
    return _frontier_gradient(np.ascontiguousarray(unknown, dtype=np.float64), rows, cols)  # type: ignore[no-any-return]


def dilate_cross(mask: np.ndarray) -> np.ndarray:
    """``mask`` or any of its 4-neighbours (``scipy.ndimage.binary_dilation`` with the cross, border False)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def goal_cost(xy: np.ndarray, goal_W: np.ndarray, linear_gain_m: float | None) -> np.ndarray:
    """``planner.critics.goal.goal_cost`` by the compiled loop (horizons up to ``GOAL_MAX_STEPS``)."""
    gain = 1.0 if linear_gain_m is None else float(linear_gain_m)
    return _goal_cost(  # type: ignore[no-any-return]
        xy, float(goal_W[0]), float(goal_W[1]), gain, linear_gain_m is not None
    )


def rollout_states(
    v_targets: np.ndarray, omega_targets: np.ndarray, steps_per_primitive: int, dt_s: float,
    start: tuple[float, float, float, float, float], limits: tuple[float, float, float], horizon_steps: int,
) -> np.ndarray:
    """``planner.primitives.rollout`` by compiled loops: ``(N, T+1, 5)``.

    Args:
        start: ``(x, y, theta, v, omega)`` of the robot.
        limits: ``(a_max dt, a_brake dt, omega_acc_max dt)`` per-step changes.
    """
    x0, y0, th0, v0, w0 = start
    dv_up, dv_down, dw = limits
    v, w = _ramps(float(v0), float(w0), v_targets, omega_targets, int(steps_per_primitive), int(horizon_steps),
                     dv_up, dv_down, dw, dt_s)
    out = np.empty((v.shape[0], horizon_steps + 1, 5))
    _integrate(float(x0), float(y0), float(th0), v, w, dt_s, out)
    return out


def far_from_all(points_W: np.ndarray, centres_W: np.ndarray, radius2_m2: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: ``planner.mapping.unexplained_laser``'s test, each point farther than its radius
    from every centre (``|p - c|^2 > r^2``, the same float64 squares and sum)."""
    return _far_from_all(  # type: ignore[no-any-return]
        np.ascontiguousarray(points_W, dtype=float), np.ascontiguousarray(centres_W, dtype=float),
        np.ascontiguousarray(radius2_m2, dtype=float),
    )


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
