"""Distance-pruned, compiled pair terms: the fast path of the tracked-human risk and the Psi pair search.

The collision losses of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV) are
kernels of the distance between a candidate and another agent's sampled
trajectory, zero beyond contact plus a band (the reach). The numpy reference
(``planner.risk.human_risk_terms``, ``planner.reveal_risk``) forms every
pair's closest approach (``planner.closest_approach``, one small matrix
product per step) and then, array by array, the kernels, the speed-weighted
band of the close pairs and the CVaR over each human's samples. The fast path:

- ``reachable``: drops the sampled trajectories that stay farther than the
  reach plus ``PRUNE_MARGIN_M`` from the box around all candidates at every
  step; their pairs' kernels are exactly 0 in the reference (the 1 cm margin
  covers the float32 rounding of its squared distances, about 1e-5 m^2), so
  dropping them changes no value;
- computes the closest approach of the rest exactly as the reference does
  (the same function, so the same float32 values);
- fuses everything after it into one compiled loop over the pairs (kernels,
  the weighted band of the close pairs with ``planner.pair_kernels``'s
  arithmetic, the CVaR per candidate and human) with no temporaries.

The values are the reference's (same float32 operations in the same order;
the CVaR sums a handful of float64 values in sorted rather than partition
order). ``tests/planner/test_fast_path.py`` checks both paths on the test scenes.
"""

from __future__ import annotations

import numpy as np

from planner.closest_approach import ClosestApproachParts, closest_approach_parts
from planner.pair_kernels import numba
from planner.primitives import SharedPrefix

#: Trajectories only this much farther than the reach from every candidate are dropped [m].
PRUNE_MARGIN_M = 0.01


def reachable(cand_xy: np.ndarray, other_xy: np.ndarray, reach_m: float) -> np.ndarray:
    """``(K,)`` sorted indices of the ``other_xy (M, T, 2)`` trajectories that come within
    ``reach_m + PRUNE_MARGIN_M`` of the box around all ``cand_xy (N, T, 2)`` at some step."""
    lo, hi = cand_xy.min(axis=0), cand_xy.max(axis=0)  # (T, 2)
    gap = np.maximum(np.maximum(lo[None] - other_xy, other_xy - hi[None]), 0.0)  # (M, T, 2)
    near = gap[..., 0] ** 2 + gap[..., 1] ** 2 < (reach_m + PRUNE_MARGIN_M) ** 2
    return np.flatnonzero(near.any(axis=1))


if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _band32(d2, reach2, offset, slope):  # type: ignore[no-untyped-def]
        """``planner.pair_kernels._kernel_at``: float32 constants from float32 contact and band."""
        if d2 >= reach2:
            return np.float32(0.0)
        v = offset - np.sqrt(d2) * slope
        v = min(max(v, np.float32(0.0)), np.float32(1.0))
        return v * v

    @numba.njit(cache=True, nogil=True, inline="always")
    def _band_np(d2, neg_slope, offset):  # type: ignore[no-untyped-def]
        """``planner.pair_kernels.kernel_numpy`` (band > 0): ``clip(sqrt(d2) * -1/band + offset, 0, 1)^2``."""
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


def human_risk_pruned(
    cand_xy: np.ndarray,
    samples_W: np.ndarray,
    contact_m: np.ndarray,
    band_m: float,
    alpha_coll: float,
    prefix: SharedPrefix | None,
    band_weight: np.ndarray | None,
    human_weight: np.ndarray | None,
    alpha_contact: float,
    compiled_pairs: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """``planner.risk.human_risk_terms`` (same arguments; ``band_m > 0``) by the pruned, fused loop.

    ``compiled_pairs``: prune and form the closest approach in ``planner.guard_pairs``'s one
    compiled loop (the ``distilled`` guard; float64 distances, so not bit-equal).
    """
    n, t_steps = cand_xy.shape[:2]
    h, s = samples_W.shape[:2]
    flat = samples_W.reshape(h * s, t_steps, 2)
    contact = np.asarray(contact_m, dtype=np.float64)
    if compiled_pairs:
        kept, (rest, shared, k) = closest_approach_pruned(cand_xy, flat, float(contact.max()) + band_m, prefix)
    else:
        kept = reachable(cand_xy, flat, float(contact.max()) + band_m)
    if kept.size == 0:
        return np.zeros((n, h)), np.zeros((n, h))
    if not compiled_pairs:
        rest, shared, k = closest_approach_parts(cand_xy, flat[kept], prefix)
    np.maximum(rest, 0.0, out=rest)
    if shared is None or prefix is None:
        shared, group, k = np.zeros((1, kept.size), np.float32), np.zeros(n, np.int64), 0
        rep = np.zeros(1, np.int64)
    else:
        np.maximum(shared, 0.0, out=shared)
        group, rep = prefix.group.astype(np.int64), prefix.representative.astype(np.int64)
    use_bw = band_weight is not None
    f32 = np.float32
    cx, cy = (np.ascontiguousarray(cand_xy[..., i], dtype=f32) for i in (0, 1))
    ox, oy = (np.ascontiguousarray(flat[..., i], dtype=f32) for i in (0, 1))
    bw = np.ascontiguousarray(band_weight, dtype=f32) if use_bw else np.zeros((n, t_steps), f32)
    hw = np.asarray(human_weight, dtype=f32) if (use_bw and human_weight is not None) else np.zeros(0, f32)
    return _human_risk(  # type: ignore[no-any-return]
        rest, shared, group, rep, int(k), kept, (kept // s).astype(np.int64), s, h, contact, float(band_m),
        cx, cy, ox, oy, bw, hw, use_bw, bool(bw.size == 0 or bw.max() <= 1.0), float(alpha_coll), float(alpha_contact),
    )


# -- the distilled guard's pair search ------------------------------------------------------
# peek's fast path above prunes with ``reachable`` and forms the closest approach of the rest as
# one float32 matrix product per step (``planner.closest_approach``): about 30 small numpy calls,
# which for the guard's 15 candidates cost more than the arithmetic. ``closest_approach_pruned``
# does both in one compiled loop: the same pruning (float64, the same box test and margin: the
# same trajectories kept), then the closest approach of the kept pairs from float64 differences
# ``(x_c - x_o)^2 + (y_c - y_o)^2``, rounded to float32 at the end, where the reference forms
# float32 ``|c|^2 - 2 c.o + |o|^2`` in coordinates centred on the robot. The guard's squared
# distances are the more accurate; the two differ by the reference's rounding (under 1e-5 m^2
# within 10 m of the robot), so a kernel value at the edge of the reach may differ by as much,
# either way. peek keeps the reference (its values are unchanged).

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _pruned_compiled(cand_xy, other_xy, reach_m, margin_m, k, rep):  # type: ignore[no-untyped-def]
        n, t_steps = cand_xy.shape[0], cand_xy.shape[1]
        m = other_xy.shape[0]
        lo = np.empty((t_steps, 2))
        hi = np.empty((t_steps, 2))
        for t in range(t_steps):
            for d in range(2):
                a = cand_xy[0, t, d]
                b = a
                for i in range(1, n):
                    v = cand_xy[i, t, d]
                    if v < a:
                        a = v
                    if v > b:
                        b = v
                lo[t, d] = a
                hi[t, d] = b
        limit2 = (reach_m + margin_m) ** 2
        keep = np.empty(m, dtype=np.int64)
        kept = 0
        for q in range(m):
            for t in range(t_steps):
                gx = max(max(lo[t, 0] - other_xy[q, t, 0], other_xy[q, t, 0] - hi[t, 0]), 0.0)
                gy = max(max(lo[t, 1] - other_xy[q, t, 1], other_xy[q, t, 1] - hi[t, 1]), 0.0)
                if gx * gx + gy * gy < limit2:
                    keep[kept] = q
                    kept += 1
                    break
        keep = keep[:kept]
        rest = np.empty((n, kept), dtype=np.float32)
        shared = np.empty((rep.size, kept), dtype=np.float32)
        for j in range(kept):
            q = keep[j]
            for i in range(n):
                best = np.inf
                for t in range(k, t_steps):
                    dx = cand_xy[i, t, 0] - other_xy[q, t, 0]
                    dy = cand_xy[i, t, 1] - other_xy[q, t, 1]
                    d2 = dx * dx + dy * dy
                    if d2 < best:
                        best = d2
                rest[i, j] = best
            for g in range(rep.size):
                best = np.inf
                for t in range(k):
                    dx = cand_xy[rep[g], t, 0] - other_xy[q, t, 0]
                    dy = cand_xy[rep[g], t, 1] - other_xy[q, t, 1]
                    d2 = dx * dx + dy * dy
                    if d2 < best:
                        best = d2
                shared[g, j] = best
        return keep, rest, shared


def closest_approach_pruned(
    cand_xy: np.ndarray, other_xy: np.ndarray, reach_m: float, prefix: SharedPrefix | None
) -> tuple[np.ndarray, ClosestApproachParts]:
    """The trajectories within reach and their closest approach to every candidate.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        other_xy: ``(M, T, 2)`` [m] sampled trajectories at the same times.
        reach_m: contact plus band [m]; trajectories farther than this plus ``PRUNE_MARGIN_M``
            from the candidates' box at every step are dropped (``reachable``'s test).
        prefix: candidates known to coincide over their first steps.

    Returns:
        ``(kept (K,), parts)``: the sorted indices kept and ``closest_approach_parts``'s parts of
        them (``(N, K)`` after the prefix, ``(G, K)`` over it, float32 [m^2]). Without numba, the
        reference functions.
    """
    if numba is None or cand_xy.shape[0] == 0:
        kept = reachable(cand_xy, other_xy, reach_m)
        return kept, closest_approach_parts(cand_xy, other_xy[kept], prefix)
    t_steps = cand_xy.shape[1]
    k = 0 if prefix is None else min(prefix.steps, t_steps)
    rep = np.zeros(0, np.int64) if k == 0 or prefix is None else prefix.representative.astype(np.int64)
    keep, rest, shared = _pruned_compiled(
        np.ascontiguousarray(cand_xy, dtype=np.float64),
        np.ascontiguousarray(other_xy, dtype=np.float64),
        float(reach_m),
        PRUNE_MARGIN_M,
        k,
        rep,
    )
    if k == 0 or prefix is None:
        return keep, ClosestApproachParts(rest, None, 0)
    return keep, ClosestApproachParts(rest, shared, k)


def warm_up_guard() -> None:
    """Compile (or load from numba's cache) ``closest_approach_pruned`` now, not in the first guarded tick."""
    xy = np.zeros((2, 3, 2))
    closest_approach_pruned(xy, xy, 0.5, SharedPrefix(1, np.zeros(2, np.int64), np.zeros(1, np.int64)))
    closest_approach_pruned(xy, xy, 0.5, None)
