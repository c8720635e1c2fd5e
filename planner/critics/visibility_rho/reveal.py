"""The math of the visibility-aware rho: a hidden human costs only until the candidate would see it in time.

The paper's rho (Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", §IV) is
``max(0, CVaR_alpha_peek(L over Psi) - eps_peek)``. Here Psi are hypothetical
humans in unseen free space (``planner.risk.sample_unseen_humans``) and the
loss of candidate n against one of them, p, is

    L(n, p) = max over steps t < c(n, p) of (v_n(t) / v_max)^2 k(|x_n(t) - h_p(t)|)

where ``k`` is the contact kernel (1 at contact, decaying over a band) and
``c(n, p) = r + (t_react + v_n(r) / a_brake) / dt`` is the first step the robot
could have stopped by, had it reacted to the human revealed at step ``r(n, p)``:
the first check step at which candidate n's own sensor footprint (its rollout
pose, ``planner.footprint``) sees h_p(r) past the walls and the seen humans'
mean predicted positions. A candidate that never reveals p is charged for its
whole horizon; one that reveals p early enough to stop is charged nothing for
the conflict that follows. So a sideways peek that reveals the passing lane
makes the pass after it cheap, and a blind full-speed pass stays expensive.

Cheap paths, so the term fits the tick budget: only (candidate, Psi) pairs
whose closest approach comes within contact plus band are evaluated
(``planner.closest_approach``); reveal checks run every ``check_every`` steps,
only for pairs not yet revealed whose loss lies late enough to be removed by a
reveal, and over the primitive tree's shared first primitive once per group;
walls are segments extracted once per map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.closest_approach import (
    ClosestApproachParts,
    closest_approach_parts,
    closest_approach_pruned,
    hit_kernel,
    min_d2_from_parts,
    reachable,
)
from planner.critics.visibility_rho.params import RhoParams
from planner.fast import base as kernels
from planner.fast.critics.visibility_rho import reveal as fast
from planner.footprint import Footprint, WallSegments, blocked_by_walls
from planner.primitives import SharedPrefix
from planner.risk import cvar


# -- per-step loss of the listed pairs, and the last step with a loss --------------------------
def pair_steps_numpy(
    cx: np.ndarray, cy: np.ndarray, hx: np.ndarray, hy: np.ndarray, w: np.ndarray,
    ca: np.ndarray, pb: np.ndarray, contact_m: float, band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, T)`` float32 ``w[ca, t] kernel(|c[ca, t] - h[pb, t]|)`` and ``(K,)`` its last positive step.

    Steps are numbered 1..T; a pair with no loss has last step 0.
    """
    dx, dy = cx[ca] - hx[pb], cy[ca] - hy[pb]
    dx *= dx
    dy *= dy
    dx += dy
    per_step = hit_kernel(dx, contact_m, band_m)
    per_step *= w[ca]
    t_steps = per_step.shape[1]
    backwards = np.ascontiguousarray((per_step > 0.0)[:, ::-1])
    first_back = backwards.argmax(axis=1)
    last = np.where(backwards[np.arange(ca.size), first_back], t_steps - first_back, 0).astype(np.int64)
    return per_step, last


def capped_max_numpy(per_step: np.ndarray, cutoff: np.ndarray) -> np.ndarray:
    """``(K,)`` max of ``per_step[k, t]`` over steps ``t + 1 < cutoff[k]`` (steps numbered 1..T)."""
    steps = np.arange(1, per_step.shape[1] + 1)
    return np.asarray((per_step * (steps[None, :] < cutoff[:, None])).max(axis=1), dtype=np.float32)


def pair_steps(
    cx: np.ndarray, cy: np.ndarray, hx: np.ndarray, hy: np.ndarray, w: np.ndarray,
    ca: np.ndarray, pb: np.ndarray, contact_m: float, band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``pair_steps_numpy``, compiled on the fast path (``planner.fast.critics.visibility_rho.reveal``)."""
    if kernels.compiled():
        return fast.pair_steps(cx, cy, hx, hy, w, ca, pb, contact_m, band_m)
    return pair_steps_numpy(cx, cy, hx, hy, w, ca, pb, contact_m, band_m)


def capped_max(per_step: np.ndarray, cutoff: np.ndarray) -> np.ndarray:
    """``capped_max_numpy``, compiled on the fast path."""
    if kernels.compiled():
        return fast.capped_max(per_step, cutoff)
    return capped_max_numpy(per_step, cutoff)


@dataclass(frozen=True)
class RevealRisk:
    """The visibility-aware rho of every candidate and what it came from.

    Attributes:
        rho: ``(N,)`` ``max(0, cvar - eps_peek)``.
        cvar: ``(N,)`` ``CVaR_alpha_peek`` of the loss over Psi.
        loss: ``(N, P)`` the loss of each candidate against each hypothetical human.
        pair_candidate: ``(M,)`` candidate of each evaluated (close enough) pair.
        pair_psi: ``(M,)`` hypothetical human of each evaluated pair.
        pair_reveal_step: ``(M,)`` first step (1..T) at which the candidate sees the human,
            or ``T + 1`` when it never does within the horizon.
    """

    rho: np.ndarray
    cvar: np.ndarray
    loss: np.ndarray
    pair_candidate: np.ndarray
    pair_psi: np.ndarray
    pair_reveal_step: np.ndarray


@dataclass(frozen=True)
class Occluders:
    """What can hide a hypothetical human from a candidate's pose.

    Attributes:
        centre_W: ``(H, T, 2)`` [m] the seen humans' mean predicted positions at steps 1..T.
        radius_m: ``(H,)`` [m] their body radii.
        walls: the static map's wall segments near the candidates.
    """

    centre_W: np.ndarray
    radius_m: np.ndarray
    walls: WallSegments


def _sees(
    eye_W: np.ndarray,
    heading_rad: np.ndarray,
    target_W: np.ndarray,
    target_index: np.ndarray,
    to_occluder_W: np.ndarray,
    occluders: Occluders,
    footprint: Footprint,
) -> np.ndarray:
    """``(Q,)`` bool: from the poses ``eye_W``, the hypothetical humans at ``target_W`` are seen.

    Args:
        eye_W, heading_rad: ``(Q, 2)``, ``(Q,)`` candidate poses.
        target_W: ``(Q, 2)`` [m] positions of the hypothetical humans.
        target_index: ``(Q,)`` row of each target in ``to_occluder_W``.
        to_occluder_W: ``(2, P, H)`` float32 [m] x and y from each hypothetical human to each
            occluding human at this step (computed once per step for all rays).
    """
    seen = footprint.covers(eye_W, heading_rad, target_W)
    idx = np.flatnonzero(seen)
    if idx.size and occluders.walls.size:
        hidden = blocked_by_walls(eye_W[idx], target_W[idx], occluders.walls)
        seen[idx[hidden]] = False
        idx = idx[~hidden]
    if idx.size and occluders.radius_m.size:
        # Disc i hides the target from the eye when it projects inside the segment target -> eye
        # and its centre lies within a radius of it: (Q, H) float32 arithmetic, no gathers of pairs.
        u = np.asarray(eye_W[idx] - target_W[idx], dtype=np.float32)  # (Q, 2)
        length2 = np.maximum(u[:, 0:1] ** 2 + u[:, 1:2] ** 2, 1e-9)
        rx, ry = to_occluder_W[0][target_index[idx]], to_occluder_W[1][target_index[idx]]  # (Q, H)
        along = rx * u[:, 0:1] + ry * u[:, 1:2]
        off2 = rx * rx + ry * ry - along * along / length2
        r2 = (occluders.radius_m.astype(np.float32) ** 2)[None, :]
        hidden = ((along > 0.0) & (along < length2) & (off2 < r2)).any(axis=1)
        seen[idx[hidden]] = False
    return seen


def _reveal_steps(
    ca: np.ndarray,
    pb: np.ndarray,
    last: np.ndarray,
    stop_steps: np.ndarray,
    cand_xy: np.ndarray,
    cand_heading_rad: np.ndarray,
    psi_W: np.ndarray,
    occluders: Occluders,
    footprint: Footprint,
    check_every: int,
    prefix: SharedPrefix | None,
) -> np.ndarray:
    """``(K,)`` first check step at which each pair's candidate sees its hypothetical human (``T + 1``:
    never), one numpy pass over the pairs still hidden per check step (the reference); on the fast
    path the same passes, pair by pair, compiled (``planner.fast.critics.visibility_rho.reveal``)."""
    if kernels.compiled():
        walls = occluders.walls
        return fast.reveal_steps(
            ca, pb, last, stop_steps, cand_xy, cand_heading_rad, psi_W, occluders.centre_W,
            occluders.radius_m, walls.start_W, walls.end_W, footprint.lidar_range_m,
            footprint.camera_range_m, footprint.camera_half_fov_rad, check_every,
        )
    t_steps = cand_xy.shape[1]
    p = psi_W.shape[0]
    reveal = np.full(ca.size, t_steps + 1, dtype=np.int64)
    group = prefix.group if prefix is not None else None
    shared = prefix.steps if prefix is not None else 0
    for step in range(max(1, check_every), t_steps + 1, max(1, check_every)):
        useful = last >= step + stop_steps[ca, step - 1]
        active = np.flatnonzero((reveal > t_steps) & useful)
        if active.size == 0:
            break
        if group is not None and step <= shared:
            # Over the shared first primitive, members of a group stand at the same pose.
            key = group[ca[active]] * p + pb[active]
            _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
            rep = active[first]
        else:
            rep, inverse = active, np.arange(active.size)
        rel = occluders.centre_W[None, :, step - 1] - psi_W[:, None, step - 1]  # (P, H, 2)
        to_occ = np.moveaxis(rel, -1, 0).astype(np.float32)  # (2, P, H)
        seen = _sees(
            cand_xy[ca[rep], step - 1],
            cand_heading_rad[ca[rep], step - 1],
            psi_W[pb[rep], step - 1],
            pb[rep],
            to_occ,
            occluders,
            footprint,
        )
        reveal[active[seen[inverse.reshape(-1)]]] = step
    return reveal


def _pairs_in_reach(
    cand_xy: np.ndarray, psi_W: np.ndarray, reach_m: float, prefix: SharedPrefix | None, compiled_pairs: bool
) -> tuple[np.ndarray, ClosestApproachParts]:
    """The hypothetical humans searched and their closest approach to every candidate.

    The reference searches all; the fast path drops those that never come within reach of any
    candidate (``planner.closest_approach.reachable``: they make no close pair), with
    ``compiled_pairs`` in the guard's one compiled loop.
    """
    if not kernels.compiled():
        return np.arange(psi_W.shape[0]), closest_approach_parts(cand_xy, psi_W, prefix)
    if compiled_pairs:
        return closest_approach_pruned(cand_xy, psi_W, reach_m, prefix)
    kept = reachable(cand_xy, psi_W, reach_m)
    return kept, closest_approach_parts(cand_xy, psi_W[kept], prefix)


def _cvar_of_losses(loss: np.ndarray, ca: np.ndarray, pb: np.ndarray, alpha: float) -> np.ndarray:
    """``(N,)`` CVaR of each candidate's losses; the fast path forms it only for candidates with
    some loss among the close pairs ``(ca, pb)`` (the others' is exactly 0)."""
    if not kernels.compiled():
        return np.asarray(cvar(loss, alpha, axis=-1))
    risk = np.zeros(loss.shape[0])
    has_loss = np.zeros(loss.shape[0], dtype=bool)
    has_loss[ca[loss[ca, pb] > 0.0]] = True
    rows = np.flatnonzero(has_loss)
    if rows.size:
        risk[rows] = cvar(loss[rows], alpha, axis=-1)
    return risk


def reveal_aware_risk(
    cand_xy: np.ndarray,
    cand_heading_rad: np.ndarray,
    cand_speed_mps: np.ndarray,
    psi_W: np.ndarray,
    occluders: Occluders,
    robot_radius_m: float,
    v_ref_mps: float,
    params: RhoParams,
    prefix: SharedPrefix | None = None,
    compiled_pairs: bool = False,
) -> RevealRisk:
    """rho for every candidate against hypothetical humans in unseen space.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        cand_heading_rad: ``(N, T)`` [rad] headings at the same steps.
        cand_speed_mps: ``(N, T)`` [m/s] speeds at the same steps.
        psi_W: ``(P, T, 2)`` [m] hypothetical humans (all unseen at step 0).
        occluders: seen humans' mean paths and the walls.
        robot_radius_m: robot body radius [m] (contact: it plus ``params.human_radius_m``).
        v_ref_mps: speed at which a conflict costs its full loss (the robot's top speed).
        params: the term's parameters: the footprint (the sensors' ranges and fields of
            view), the band beyond contact, reaction time and braking, the step, the reveal
            checks (every ``reveal_check_steps`` steps), the CVaR level and tolerance.
        prefix: candidates known to coincide over their first steps.
        compiled_pairs: on the fast path, prune and form the closest approach in the guard's one
            compiled loop (``planner.closest_approach.closest_approach_pruned``; float64 distances, so not bit-equal).
    """
    contact_m = robot_radius_m + params.human_radius_m
    band_m, dt_s, footprint = params.psi_band_m, params.dt_s, params.footprint
    reaction_time_s, brake_mps2 = params.reaction_time_s, params.a_brake_mps2
    n, t_steps = cand_speed_mps.shape
    p = psi_W.shape[0]
    none = np.zeros(0, dtype=np.int64)
    if p == 0 or n == 0:
        zeros = np.zeros(n)
        return RevealRisk(zeros, zeros, np.zeros((n, p)), none, none, none)
    kept, parts = _pairs_in_reach(cand_xy, psi_W, contact_m + band_m, prefix, compiled_pairs)
    d2 = min_d2_from_parts(parts, prefix)
    ca, pb = np.nonzero(d2 < (contact_m + band_m) ** 2)
    pb = kept[pb]
    loss = np.zeros((n, p))
    reveal = np.full(ca.size, t_steps + 1, dtype=np.int64)
    if ca.size:
        # Per-step loss of the close pairs, (M, T), and the last step with a loss (0: none).
        cx, cy = cand_xy[..., 0].astype(np.float32), cand_xy[..., 1].astype(np.float32)
        hx, hy = psi_W[..., 0].astype(np.float32), psi_W[..., 1].astype(np.float32)
        speed_w = (np.clip(cand_speed_mps / max(v_ref_mps, 1e-6), 0.0, None) ** 2).astype(np.float32)
        per_step, last = pair_steps(cx, cy, hx, hy, speed_w, ca, pb, contact_m, band_m)
        # A reveal at step k removes the loss from step k + stop(k) on, stop(k) the steps
        # to react and brake from the speed at k: pairs with no loss that late need no check.
        stop_steps = (reaction_time_s + cand_speed_mps / brake_mps2) / dt_s  # (N, T)
        reveal = _reveal_steps(
            ca, pb, last, stop_steps, cand_xy, cand_heading_rad, psi_W, occluders, footprint,
            params.reveal_check_steps, prefix,
        )
        # The robot stops by step c: reaction, then braking from its speed at the reveal.
        at = np.minimum(reveal, t_steps) - 1
        stop_s = reaction_time_s + cand_speed_mps[ca, at] / brake_mps2
        cutoff = np.where(reveal > t_steps, t_steps + 1, reveal + stop_s / dt_s)
        loss[ca, pb] = capped_max(per_step, cutoff)  # the loss before the robot could have stopped
    risk = _cvar_of_losses(loss, ca, pb, params.alpha_peek)
    return RevealRisk(np.maximum(0.0, risk - params.eps_peek), risk, loss, ca, pb, reveal)
