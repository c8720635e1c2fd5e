"""Compiled loops of ``planner.risk``: the tracked-human pair terms, the hidden Psi's draw and walk.

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV):

- ``human_risk``: ``planner.risk.human_risk_terms`` after the pruning of
  ``planner.risk.human_risk_pruned``: the kernels, the speed-weighted band of
  the close pairs (``planner.fast.closest_approach.kernel_at``'s arithmetic)
  and the CVaR per candidate and human fused into one loop with no
  temporaries. The values are the reference's (same float32 operations in the
  same order; the CVaR sums a handful of float64 values in sorted rather than
  partition order); ``tests/planner/test_fast_path.py`` checks both paths.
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
  other one (the envelope's order, not scipy's). The guard uses these; peek
  keeps scipy's, so its Psi are unchanged.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _band32(d2, reach2, offset, slope):  # type: ignore[no-untyped-def]
        """``planner.fast.closest_approach.kernel_at``: float32 constants from float32 contact and band."""
        if d2 >= reach2:
            return np.float32(0.0)
        v = offset - np.sqrt(d2) * slope
        v = min(max(v, np.float32(0.0)), np.float32(1.0))
        return v * v

    @numba.njit(cache=True, nogil=True, inline="always")
    def _band_np(d2, neg_slope, offset):  # type: ignore[no-untyped-def]
        """``planner.closest_approach.hit_kernel`` (band > 0): ``clip(sqrt(d2) * -1/band + offset, 0, 1)^2``."""
        v = np.sqrt(d2) * neg_slope + offset
        v = min(max(v, np.float32(0.0)), np.float32(1.0))
        return v * v

    @numba.njit(cache=True, nogil=True)
    def _cvar_row(values, alpha, buf):  # type: ignore[no-untyped-def]
        """``planner.risk.cvar`` of one row of float64 losses (``buf``: scratch of the same size).

        Keeps only the ``whole + 1`` largest values, ascending (the same values, summed in the
        same ascending order as after a full sort)."""
        s = values.size
        mass = alpha * s
        whole = min(int(np.floor(mass + 1e-12)), s)
        frac = mass - whole
        if whole >= s:
            return values.sum() / s
        m = whole + 1
        count = 0
        for i in range(s):
            v = values[i]
            if count < m:
                j = count
                count += 1
            elif v > buf[0]:
                j = 0
                while j + 1 < m and buf[j + 1] < v:  # drop the smallest, slide the rest down
                    buf[j] = buf[j + 1]
                    j += 1
                buf[j] = v
                continue
            else:
                continue
            while j > 0 and buf[j - 1] > v:
                buf[j] = buf[j - 1]
                j -= 1
            buf[j] = v
        total = 0.0
        for i in range(m - whole, m):
            total += buf[i]
        if frac > 1e-12:
            total = total + frac * buf[0]
        return total / mass

    @numba.njit(cache=True, nogil=True, fastmath={"nnan", "ninf"})
    def _weighted_max(cx, cy, ox, oy, bw, a, j, t0, t1, reach2, offset, slope):  # type: ignore[no-untyped-def]
        """``max_t bw[a, t] _band32(|c[a, t] - o[j, t]|^2)`` over steps ``t0 <= t < t1``, branch-free
        (so it vectorises; no NaN or infinity ever enters, so the flags change no value)."""
        best = np.float32(0.0)
        for t in range(t0, t1):
            dx = cx[a, t] - ox[j, t]
            dy = cy[a, t] - oy[j, t]
            d2 = dx * dx + dy * dy
            v = offset - np.sqrt(d2) * slope
            v = min(max(v, np.float32(0.0)), np.float32(1.0))
            v = np.float32(0.0) if d2 >= reach2 else v * v
            best = max(best, v * bw[a, t])
        return best

    @numba.njit(cache=True, nogil=True)
    def _human_risk(  # type: ignore[no-untyped-def]
        rest, shared, group, rep, k_prefix, kept, human_of, s, h, contact, band,
        cx, cy, ox, oy, bw, hw, use_bw, hit_saturates, alpha, alpha_contact,
    ):
        n, t_steps = cx.shape
        p_coll = np.zeros((n, h))
        p_touch = np.zeros((n, h))
        loss = np.zeros((h, s))
        touch = np.zeros((h, s))
        dirty = np.zeros(h, dtype=np.bool_)
        buf = np.zeros(s)
        band32 = np.float32(band)
        # Per-human constants, rounded as the reference rounds them (python floats cast to float32).
        reach2 = np.empty(h, dtype=np.float32)
        far2 = np.empty(h, dtype=np.float32)
        r2 = np.empty(h, dtype=np.float32)
        offset = np.empty(h, dtype=np.float32)
        reach2_32 = np.empty(h, dtype=np.float32)
        offset32 = np.empty(h, dtype=np.float32)
        for i in range(h):
            r = contact[i]
            r32 = np.float32(r)
            reach2[i] = np.float32((r + band) * (r + band))
            far2[i] = np.float32((r + band + 0.01) * (r + band + 0.01))
            r2[i] = np.float32(r * r)
            offset[i] = np.float32((r + band) / band)
            reach2_32[i] = np.float32((r32 + band32) * (r32 + band32))
            offset32[i] = np.float32((r32 + band32) / band32)
        neg_slope = np.float32(-1.0 / band)
        slope32 = np.float32(np.float32(1.0) / band32)
        # The weighted band over the shared prefix, once per group (its representative), as the reference.
        head_w = np.zeros((rep.size, kept.size), dtype=np.float32)
        if use_bw and k_prefix > 0:
            for g in range(rep.size):
                for q in range(kept.size):
                    i = human_of[q]
                    if shared[g, q] < reach2[i]:
                        head_w[g, q] = _weighted_max(
                            cx, cy, ox, oy, bw, rep[g], kept[q], 0, k_prefix, reach2_32[i], offset32[i], slope32
                        )
        for a in range(n):
            g = group[a]
            for q in range(kept.size):
                i = human_of[q]
                d_rest = rest[a, q]
                d_head = shared[g, q] if k_prefix > 0 else np.float32(np.inf)
                d2 = min(d_rest, d_head)
                if d2 >= far2[i]:
                    continue  # 1 cm beyond every kernel's reach: the reference's loss and touch are exactly 0
                hit = np.float32(1.0) if d2 < r2[i] else np.float32(0.0)
                band_loss = _band_np(d2, neg_slope, offset[i])
                if use_bw and hit > 0.0 and hit_saturates:
                    value = hit  # contact: 1, which no weighted band (weights and kernels <= 1) exceeds
                elif use_bw:
                    j = kept[q]
                    value = np.float32(0.0)
                    if d_rest < reach2[i]:
                        value = _weighted_max(cx, cy, ox, oy, bw, a, j, k_prefix, t_steps, reach2_32[i], offset32[i], slope32)
                    if d_head < reach2[i]:
                        value = max(value, head_w[g, q])
                    value = max(value, hit)
                    if hw.size:
                        value = max(value, band_loss * hw[i])
                else:
                    value = band_loss
                slot = kept[q] - i * s
                loss[i, slot] = value
                touch[i, slot] = hit
                dirty[i] = True
            for i in range(h):
                if not dirty[i]:
                    continue
                if loss[i].max() > 0.0:
                    p_coll[a, i] = _cvar_row(loss[i], alpha, buf)
                if touch[i].max() > 0.0:
                    p_touch[a, i] = _cvar_row(touch[i], alpha_contact, buf)
                loss[i] = 0.0
                touch[i] = 0.0
                dirty[i] = False
        return p_coll, p_touch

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


def human_risk(
    rest: np.ndarray, shared: np.ndarray, group: np.ndarray, rep: np.ndarray, prefix_steps: int,
    kept: np.ndarray, human_of: np.ndarray, samples: int, humans: int, contact_m: np.ndarray, band_m: float,
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, band_weight: np.ndarray,
    human_weight: np.ndarray, use_band_weight: bool, hit_saturates: bool, alpha: float, alpha_contact: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(p_coll (N, H), p_contact (N, H))`` of the kept pairs: ``planner.risk.human_risk_pruned``'s loop.

    Args:
        rest, shared: the kept trajectories' closest approach after and over the prefix [m^2].
        group, rep: each candidate's prefix group and each group's representative.
        prefix_steps: the prefix length [steps].
        kept, human_of: the kept trajectories (``human * samples + sample``) and their human.
        samples, humans: S and H.
        contact_m: ``(H,)`` contact distances [m]; band_m: the band [m].
        cx, cy, ox, oy: float32 candidate and sample coordinates ``(N, T)``, ``(H S, T)``.
        band_weight, human_weight: float32 weights (empty or zeros when unused).
        use_band_weight: the band is weighted; hit_saturates: no band weight exceeds 1.
        alpha, alpha_contact: the CVaR levels.
    """
    return _human_risk(  # type: ignore[no-any-return]
        rest, shared, group, rep, prefix_steps, kept, human_of, samples, humans, contact_m, band_m,
        cx, cy, ox, oy, band_weight, human_weight, use_band_weight, hit_saturates, alpha, alpha_contact,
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
