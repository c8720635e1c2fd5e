"""Compiled loops of ``planner.closest_approach``: the collision kernel, the weighted worst step
of listed pairs, and the guard's pruned pair search.

- ``kernel_at``: ``planner.closest_approach.hit_kernel`` of one float32 squared
  distance, the same operations in the same order (inlined into the loops here
  and in ``planner.fast.critics.visibility_rho.reveal``);
- ``weighted_max``: ``planner.closest_approach.weighted_max_numpy``, gather,
  kernel, weight and reduction fused into one loop with no temporaries (float32
  arithmetic in the same order up to rounding; ``tests/planner/test_pair_kernels.py``);
- ``pruned``: the ``distilled`` guard's pair search
  (``planner.closest_approach.closest_approach_pruned``): ``reachable``'s pruning
  and the closest approach of the kept pairs in one loop, float64 differences
  rounded to float32 at the end (the reference forms float32 ``|c|^2 - 2 c.o + |o|^2``
  in coordinates centred on the robot, so the two differ by the reference's
  rounding, under 1e-5 m^2 within 10 m of the robot; peek keeps the reference).
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def kernel_at(d2, contact, band):  # type: ignore[no-untyped-def]
        """``planner.closest_approach.hit_kernel`` of one float32 squared distance, the same operations in the same order."""
        if band <= 0.0:
            return np.float32(1.0) if d2 < np.float32(contact * contact) else np.float32(0.0)
        if d2 >= np.float32((contact + band) * (contact + band)):
            return np.float32(0.0)
        v = np.float32((contact + band) / band) - np.sqrt(d2) * np.float32(1.0 / band)
        v = min(max(v, np.float32(0.0)), np.float32(1.0))
        return v * v

    @numba.njit(cache=True, nogil=True)
    def _weighted_max_numba(cx, cy, ox, oy, w, ci, oi, contact, band, out):  # type: ignore[no-untyped-def]
        for k in range(ci.size):
            a, b = ci[k], oi[k]
            best = np.float32(0.0)
            for t in range(cx.shape[1]):
                dx = cx[a, t] - ox[b, t]
                dy = cy[a, t] - oy[b, t]
                v = kernel_at(dx * dx + dy * dy, contact, band) * w[a, t]
                if v > best:
                    best = v
            out[a, b] = best
        return out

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



def weighted_max(
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, w: np.ndarray,
    ci: np.ndarray, oi: np.ndarray, contact_m: float, band_m: float, out: np.ndarray,
) -> np.ndarray:
    """``planner.closest_approach.weighted_max_numpy`` compiled (same arguments, float32 contiguous arrays)."""
    return _weighted_max_numba(cx, cy, ox, oy, w, ci, oi, np.float32(contact_m), np.float32(band_m), out)  # type: ignore[no-any-return]


def pruned(
    cand_xy: np.ndarray, other_xy: np.ndarray, reach_m: float, margin_m: float, prefix_steps: int, rep: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(kept (K,), after_prefix (N, K), over_prefix (G, K))`` float32 [m^2]: the trajectories of
    ``other_xy (M, T, 2)`` within ``reach_m + margin_m`` of the box around ``cand_xy (N, T, 2)``
    at some step, and their closest approach after and (per representative ``rep``) over the
    first ``prefix_steps``."""
    return _pruned_compiled(  # type: ignore[no-any-return]
        np.ascontiguousarray(cand_xy, dtype=np.float64),
        np.ascontiguousarray(other_xy, dtype=np.float64),
        float(reach_m),
        float(margin_m),
        int(prefix_steps),
        rep,
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) the loops now, not inside the first timed tick."""
    xy = np.zeros((1, 2), dtype=np.float32)
    pair = np.zeros(1, dtype=np.int64)
    weighted_max(xy, xy, xy, xy, xy, pair, pair, 0.5, 0.3, np.zeros((1, 1), dtype=np.float32))
