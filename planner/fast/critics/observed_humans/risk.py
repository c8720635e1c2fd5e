"""Compiled loops of ``planner.critics.observed_humans.risk``: the tracked-human pair terms.

- ``human_risk``: ``planner.critics.observed_humans.risk.human_risk_terms`` after the
  pruning of ``human_risk_pruned`` there: the kernels, the speed-weighted band of
  the close pairs (``planner.fast.closest_approach.kernel_at``'s arithmetic)
  and the CVaR per candidate and human fused into one loop with no
  temporaries. The values are the reference's (same float32 operations in the
  same order; the CVaR sums a handful of float64 values in sorted rather than
  partition order); ``tests/planner/test_fast_path.py`` checks both paths.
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


def human_risk(
    rest: np.ndarray, shared: np.ndarray, group: np.ndarray, rep: np.ndarray, prefix_steps: int,
    kept: np.ndarray, human_of: np.ndarray, samples: int, humans: int, contact_m: np.ndarray, band_m: float,
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, band_weight: np.ndarray,
    human_weight: np.ndarray, use_band_weight: bool, hit_saturates: bool, alpha: float, alpha_contact: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(p_coll (N, H), p_contact (N, H))`` of the kept pairs: ``planner.critics.observed_humans.risk.human_risk_pruned``'s loop.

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
