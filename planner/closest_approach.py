"""Pairwise closest approach of candidate trajectories and other agents' sampled trajectories.

The collision losses of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV) need,
for every candidate and every sampled trajectory of a human (tracked or
hypothetical), the worst per-step loss of a distance kernel. This module holds
those kernels, shared by the observed-human and unseen-space critics:

- ``hit_kernel``: loss of a centre distance, 1 at contact, decaying
  quadratically to 0 over a band.
- ``closest_approach_parts`` / ``pairwise_min_d2``: the smallest squared
  distance over time of every pair, one small matrix product per step, with a
  shared prefix of the primitive tree evaluated once per group.
- ``pairwise_max_loss``: the worst per-step (optionally weighted) kernel loss
  of every pair; only pairs that come close are evaluated step by step
  (``weighted_max_numpy``, compiled on the fast path: ``planner.fast.closest_approach``).
- ``reachable`` and ``closest_approach_pruned``: the fast path's pruning of
  the trajectories that never come within reach of any candidate, and the
  ``distilled`` guard's pruned pair search in one compiled loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from planner.fast import base as kernels
from planner.fast import closest_approach as fast
from planner.primitives import SharedPrefix


class ClosestApproachParts(NamedTuple):
    """Closest approach split at the end of a shared prefix.

    Attributes:
        after_prefix: ``(N, M)`` float32 [m^2] over the steps after the prefix.
        over_prefix: ``(G, M)`` float32 [m^2] per prefix group over the prefix (None without one).
        prefix_steps: length of the prefix [steps] (0 without one).
    """

    after_prefix: np.ndarray
    over_prefix: np.ndarray | None
    prefix_steps: int


def hit_kernel(d2: np.ndarray, contact_m: float, band_m: float) -> np.ndarray:
    """Collision loss of a squared centre distance: 1 at contact, decaying to 0 over ``band_m``."""
    if band_m <= 0.0:
        return (d2 < contact_m * contact_m).astype(d2.dtype)
    out = np.sqrt(d2)
    out *= -1.0 / band_m
    out += (contact_m + band_m) / band_m
    np.clip(out, 0.0, 1.0, out=out)
    out *= out
    return out



def weighted_max_numpy(
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, w: np.ndarray,
    ci: np.ndarray, oi: np.ndarray, contact_m: float, band_m: float, out: np.ndarray, chunk: int = 16384,
) -> np.ndarray:
    """``out[ci, oi] = max_t w[ci, t] kernel(|c[ci, t] - o[oi, t]|)``; other entries untouched.

    Args:
        cx, cy: ``(A, T)`` float32 candidate coordinates [m]; ox, oy: ``(B, T)`` the others'.
        w: ``(A, T)`` float32 per-step weight of each candidate.
        ci, oi: ``(K,)`` int64 pairs to evaluate.
        contact_m, band_m: kernel geometry [m].
        out: ``(A, B)`` float32, written in place and returned.
    """
    for lo in range(0, ci.size, chunk):
        a, b = ci[lo : lo + chunk], oi[lo : lo + chunk]
        dx = cx[a]
        dx -= ox[b]
        dy = cy[a]
        dy -= oy[b]
        dx *= dx
        dy *= dy
        dx += dy
        val = hit_kernel(dx, contact_m, band_m)
        val *= w[a]
        out[a, b] = val.max(axis=1)
    return out



def _min_d2_steps(lhs: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``min_t |a_t|^2 - 2 a_t.b_t + |b_t|^2`` from stacked ``(T, A, 4)`` and ``(T, 4, B)``."""
    best = np.full((lhs.shape[1], rhs.shape[2]), np.inf, dtype=np.float32)
    step = np.empty_like(best)
    for t in range(lhs.shape[0]):
        np.matmul(lhs[t], rhs[t], out=step)
        np.minimum(best, step, out=best)
    return best


def closest_approach_parts(
    cand_xy: np.ndarray, other_xy: np.ndarray, prefix: SharedPrefix | None
) -> ClosestApproachParts:
    """Closest approach over the steps after the shared prefix ``(N, M)``, over the
    prefix per group ``(G, M)`` (None without a prefix), and the prefix length.

    Args:
        cand_xy: ``(N, T, 2)`` [m].
        other_xy: ``(M, T, 2)`` [m] at the same times.
        prefix: candidates known to coincide over their first steps.
    """
    n, t_steps, _ = cand_xy.shape
    m = other_xy.shape[0]
    centre = cand_xy[:, 0].mean(axis=0) if n else np.zeros(2)
    c_t = np.moveaxis(np.asarray(cand_xy - centre, dtype=np.float32), 1, 0)  # (T, N, 2)
    o_t = np.moveaxis(np.asarray(other_xy - centre, dtype=np.float32), 1, 0)  # (T, M, 2)
    lhs = np.empty((t_steps, n, 4), dtype=np.float32)
    lhs[..., :2] = c_t
    # x^2 + y^2 written out: numpy's sum over an axis of two adds the same two terms, slower.
    lhs[..., 2] = c_t[..., 0] ** 2 + c_t[..., 1] ** 2
    lhs[..., 3] = 1.0
    rhs = np.empty((t_steps, 4, m), dtype=np.float32)
    rhs[:, 0] = -2.0 * o_t[..., 0]
    rhs[:, 1] = -2.0 * o_t[..., 1]
    rhs[:, 2] = 1.0
    rhs[:, 3] = o_t[..., 0] ** 2 + o_t[..., 1] ** 2
    k = 0 if prefix is None else min(prefix.steps, t_steps)
    rest = _min_d2_steps(lhs[k:], rhs[k:])
    np.maximum(rest, 0.0, out=rest)
    if prefix is None or k == 0:
        return ClosestApproachParts(rest, None, 0)
    shared = _min_d2_steps(lhs[:k, prefix.representative], rhs[:k])
    np.maximum(shared, 0.0, out=shared)
    return ClosestApproachParts(rest, shared, k)


def pairwise_min_d2(
    cand_xy: np.ndarray, other_xy: np.ndarray, prefix: SharedPrefix | None = None
) -> np.ndarray:
    """Smallest squared distance over time of every (candidate, other) pair.

    Each step is one small matrix product, ``|c|^2 - 2 c.o + |o|^2``, in
    coordinates centred on the candidates' start so float32 keeps mm accuracy.
    Over a shared prefix only one candidate per group is evaluated.

    Args:
        cand_xy: ``(N, T, 2)`` [m].
        other_xy: ``(M, T, 2)`` [m] at the same times.
        prefix: candidates known to coincide over their first steps.

    Returns:
        ``(N, M)`` float32 [m^2].
    """
    return min_d2_from_parts(closest_approach_parts(cand_xy, other_xy, prefix), prefix)


def min_d2_from_parts(parts: ClosestApproachParts, prefix: SharedPrefix | None) -> np.ndarray:
    """``(N, M)`` closest approach over all steps from the parts of ``closest_approach_parts``."""
    rest, shared, _ = parts
    if shared is not None and prefix is not None:
        return np.minimum(rest, shared[prefix.group])
    return rest.copy()


def _weighted_max_on_pairs(
    cx: np.ndarray,
    cy: np.ndarray,
    ox: np.ndarray,
    oy: np.ndarray,
    w: np.ndarray,
    near: np.ndarray,
    contact_m: float,
    band_m: float,
    chunk: int,
) -> np.ndarray:
    """``max_t w * kernel`` for the pairs where ``near`` (A, B) is set; 0 elsewhere."""
    loss = np.zeros(near.shape, dtype=np.float32)
    ci, oi = np.nonzero(near)
    if kernels.compiled() and ci.size:
        return fast.weighted_max(cx, cy, ox, oy, w, ci, oi, contact_m, band_m, loss)
    return weighted_max_numpy(cx, cy, ox, oy, w, ci, oi, contact_m, band_m, loss, chunk)


def pairwise_max_loss(
    cand_xy: np.ndarray,
    other_xy: np.ndarray,
    contact_m: float,
    band_m: float,
    weight: np.ndarray | None = None,
    prefix: SharedPrefix | None = None,
    chunk: int = 16384,
    parts: ClosestApproachParts | None = None,
) -> np.ndarray:
    """Worst per-step kernel loss of every (candidate, other trajectory) pair.

    Without weights the kernel is monotone in distance, so the worst step is the
    closest one and ``pairwise_min_d2`` gives the answer. With weights, only the
    pairs that come within ``contact_m + band_m`` can have a loss; those are
    evaluated step by step (all others are pruned, their loss is 0), per group
    over the shared prefix and per candidate after it.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        other_xy: ``(M, T, 2)`` [m] positions of the other agents' samples at the same times.
        contact_m: centre distance of contact [m].
        band_m: width of the decaying band beyond contact [m].
        weight: ``(N, T)`` per-step weight of a candidate's conflicts (None: 1);
            members of a prefix group must share it over the prefix.
        prefix: candidates known to coincide over their first steps.
        chunk: pairs evaluated per batch in the weighted case.
        parts: the closest-approach parts of these very arguments, when already computed.

    Returns:
        ``(N, M)`` ``max_t weight[n, t] * kernel(|cand[n, t] - other[m, t]|)``.
    """
    n = cand_xy.shape[0]
    m = other_xy.shape[0]
    if n == 0 or m == 0:
        return np.zeros((n, m), dtype=np.float32)
    if weight is None:
        return hit_kernel(pairwise_min_d2(cand_xy, other_xy, prefix), contact_m, band_m)
    rest, shared, k = parts if parts is not None else closest_approach_parts(cand_xy, other_xy, prefix)
    reach2 = (contact_m + band_m) ** 2
    w32 = np.asarray(weight, dtype=np.float32)
    cx = np.asarray(cand_xy[..., 0], dtype=np.float32)
    cy = np.asarray(cand_xy[..., 1], dtype=np.float32)
    ox = np.asarray(other_xy[..., 0], dtype=np.float32)
    oy = np.asarray(other_xy[..., 1], dtype=np.float32)
    loss = _weighted_max_on_pairs(
        np.ascontiguousarray(cx[:, k:]),
        np.ascontiguousarray(cy[:, k:]),
        np.ascontiguousarray(ox[:, k:]),
        np.ascontiguousarray(oy[:, k:]),
        np.ascontiguousarray(w32[:, k:]),
        rest < reach2,
        contact_m,
        band_m,
        chunk,
    )
    if shared is not None and prefix is not None:
        rep = prefix.representative
        head = _weighted_max_on_pairs(
            np.ascontiguousarray(cx[rep, :k]),
            np.ascontiguousarray(cy[rep, :k]),
            np.ascontiguousarray(ox[:, :k]),
            np.ascontiguousarray(oy[:, :k]),
            np.ascontiguousarray(w32[rep, :k]),
            shared < reach2,
            contact_m,
            band_m,
            chunk,
        )
        np.maximum(loss, head[prefix.group], out=loss)
    return loss


#: Trajectories only this much farther than the reach from every candidate are dropped [m].
PRUNE_MARGIN_M = 0.01


def reachable(cand_xy: np.ndarray, other_xy: np.ndarray, reach_m: float) -> np.ndarray:
    """``(K,)`` sorted indices of the ``other_xy (M, T, 2)`` trajectories that come within
    ``reach_m + PRUNE_MARGIN_M`` of the box around all ``cand_xy (N, T, 2)`` at some step."""
    lo, hi = cand_xy.min(axis=0), cand_xy.max(axis=0)  # (T, 2)
    gap = np.maximum(np.maximum(lo[None] - other_xy, other_xy - hi[None]), 0.0)  # (M, T, 2)
    near = gap[..., 0] ** 2 + gap[..., 1] ** 2 < (reach_m + PRUNE_MARGIN_M) ** 2
    return np.flatnonzero(near.any(axis=1))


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
    if kernels.numba is None or cand_xy.shape[0] == 0:
        kept = reachable(cand_xy, other_xy, reach_m)
        return kept, closest_approach_parts(cand_xy, other_xy[kept], prefix)
    t_steps = cand_xy.shape[1]
    k = 0 if prefix is None else min(prefix.steps, t_steps)
    rep = np.zeros(0, np.int64) if k == 0 or prefix is None else prefix.representative.astype(np.int64)
    keep, rest, shared = fast.pruned(cand_xy, other_xy, reach_m, PRUNE_MARGIN_M, k, rep)
    if k == 0 or prefix is None:
        return keep, ClosestApproachParts(rest, None, 0)
    return keep, ClosestApproachParts(rest, shared, k)

