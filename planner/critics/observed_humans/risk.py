"""The observed humans' risk: p_coll^i against each tracked human's predicted samples, and the contact CVaR.

Sharma & How, "Look Before You Leap" (§IV): ``p_coll^i`` is a CVaR (level
``alpha_coll``) over human i's predicted samples of the candidate's loss
against that sample, 1 at body contact and decaying over the band beyond it,
from the pairwise kernels of ``planner.closest_approach``. The contact-only
CVaR comes out of the same pass (``planner.critics.contact`` weighs it). The
numpy reference is here; the compiled loop of the fast path is
``planner.fast.critics.observed_humans.risk``.
"""

from __future__ import annotations

import numpy as np

from planner.closest_approach import (
    closest_approach_parts,
    closest_approach_pruned,
    hit_kernel,
    min_d2_from_parts,
    pairwise_max_loss,
    reachable,
)
from planner.fast import base as kernels
from planner.fast.critics.observed_humans import risk as fast
from planner.primitives import SharedPrefix
from planner.risk import cvar


def human_risk_terms(
    cand_xy: np.ndarray,
    samples_W: np.ndarray,
    contact_m: np.ndarray,
    band_m: float,
    alpha_coll: float,
    prefix: SharedPrefix | None = None,
    band_weight: np.ndarray | None = None,
    human_weight: np.ndarray | None = None,
    alpha_contact: float = 1.0,
    compiled_pairs: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """p_coll^i (contact or band) and the contact-only CVaR, per candidate and tracked human.

    A sample's loss is 1 when it touches the candidate's body at some step; otherwise
    the soft band's kernel times ``max(band_weight[t], human_weight[i])``: the
    band counts in full when the robot or the human moves fast, and little when a
    robot creeps past a standing human. The contact CVaR counts touching samples only.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        samples_W: ``(H, S, T, 2)`` [m] predicted samples.
        contact_m: ``(H,)`` [m] contact distance (robot radius + human radius).
        band_m: soft band beyond contact [m] (personal space).
        alpha_coll: CVaR level over the S samples.
        prefix: candidates known to coincide over their first steps.
        band_weight: ``(N, T)`` weight of the band at each step (None: 1); contact always counts 1.
        human_weight: ``(H,)`` least weight of each human's band (None: 0), used with ``band_weight``.
        alpha_contact: CVaR level of the contact-only term (1: the fraction of samples that touch).
        compiled_pairs: on the fast path, the guard's compiled pair search (``planner.closest_approach.closest_approach_pruned``).

    Returns:
        ``(p_coll (N, H), p_contact (N, H))``, both in [0, 1].
    """
    n = cand_xy.shape[0]
    h, s = samples_W.shape[:2]
    if h == 0 or n == 0:  # nothing to pair (no candidate scored: the fail-safe admitted none)
        return np.zeros((n, h)), np.zeros((n, h))
    if kernels.compiled() and n and band_m > 0.0:
        # The distance-pruned compiled loop (human_risk_pruned); below, the numpy reference.
        return human_risk_pruned(
            cand_xy, samples_W, contact_m, band_m, alpha_coll, prefix, band_weight, human_weight, alpha_contact,
            compiled_pairs=compiled_pairs,
        )
    out = np.zeros((n, h))
    touch = np.zeros((n, h))
    # Humans share contact distances in practice; group them to batch the pair search.
    for radius in np.unique(contact_m):
        idx = np.nonzero(contact_m == radius)[0]
        flat = samples_W[idx].reshape(idx.size * s, samples_W.shape[2], 2)
        parts = closest_approach_parts(cand_xy, flat, prefix)
        d2 = min_d2_from_parts(parts, prefix)
        hit = hit_kernel(d2, float(radius), 0.0)
        if band_weight is None:
            loss = hit_kernel(d2, float(radius), band_m)
        else:
            loss = pairwise_max_loss(
                cand_xy, flat, float(radius), band_m, weight=band_weight, prefix=prefix, parts=parts
            )
            np.maximum(loss, hit, out=loss)
            if human_weight is not None:
                per_sample = np.repeat(np.asarray(human_weight, dtype=np.float32)[idx], s)
                np.maximum(loss, hit_kernel(d2, float(radius), band_m) * per_sample[None, :], out=loss)
        for values, dest, alpha in ((loss, out, alpha_coll), (hit, touch, alpha_contact)):
            values = values.reshape(n, idx.size, s)
            # Only (candidate, human) rows with some loss need the CVaR; the rest are 0.
            risky = values.max(axis=-1) > 0.0
            block = np.zeros((n, idx.size))
            if risky.any():
                block[risky] = cvar(values[risky], alpha, axis=-1)
            dest[:, idx] = block
    return out, touch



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
    """``human_risk_terms`` (same arguments; ``band_m > 0``) by the pruned, fused loop.

    The fast path of the tracked-human risk: drops the sampled trajectories that stay farther than
    the reach plus ``planner.closest_approach.PRUNE_MARGIN_M`` from the box around all candidates at
    every step (their pairs' kernels are exactly 0 in the reference: the 1 cm margin covers the
    float32 rounding of its squared distances, about 1e-5 m^2), forms the closest approach of the
    rest exactly as the reference does, and fuses everything after it into one compiled loop
    (``planner.fast.critics.observed_humans.risk.human_risk``).

    ``compiled_pairs``: prune and form the closest approach in
    ``planner.closest_approach.closest_approach_pruned``'s one compiled loop (the ``distilled``
    guard; float64 distances, so not bit-equal).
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
    return fast.human_risk(
        rest, shared, group, rep, int(k), kept, (kept // s).astype(np.int64), s, h, contact, float(band_m),
        cx, cy, ox, oy, bw, hw, use_bw, bool(bw.size == 0 or bw.max() <= 1.0), float(alpha_coll), float(alpha_contact),
    )
