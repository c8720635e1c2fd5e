"""Risk terms: sample CVaR, collision losses against sampled humans, hypothetical humans Psi.

Implements the risk side of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV):

- ``cvar``: the sample conditional value-at-risk of Rockafellar & Uryasev
  (2000), ``CVaR_alpha(L) = min_z z + E[(L - z)+] / alpha``: for S equally likely
  samples it is the mean of the worst ``alpha * S`` of them, the boundary sample
  counted fractionally. alpha = 1 is the mean; small alpha looks at the worst
  cases (Majumdar & Pavone 2020 argue for CVaR as the risk metric in robotics).
- ``pairwise_max_loss``: for every candidate trajectory and every sampled
  trajectory of another agent, the worst per-step loss of a distance kernel,
  evaluated only on pairs whose time-block bounding boxes can overlap.
- ``sample_hypothetical_humans``: Psi, humans that may enter the seen region
  from the frontier, sampled uniformly along it with headings around the
  inward normal and speeds up to the human top speed, rolled forward at
  constant velocity.
- ``unseen_risk``: rho = max(0, CVaR_alpha_peek(loss over Psi) - eps_peek), where
  a conflict weighs ``(v / v_max)^2`` (the robot's speed at the conflict, so a
  slow peek is cheap and a blind fast pass is expensive) times
  ``exp(-t / tau)`` (a later conflict leaves time to see and react).
"""

from __future__ import annotations

import numpy as np


def cvar(losses: np.ndarray, alpha: float, axis: int = -1) -> np.ndarray:
    """Sample CVaR along ``axis``: mean of the worst ``alpha`` fraction of equally likely samples.

    Args:
        losses: array of losses; ``axis`` indexes the samples.
        alpha: level in (0, 1].

    Returns:
        ``losses`` reduced along ``axis``.

    Raises:
        ValueError: alpha outside (0, 1] or no samples.
    """
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    values = np.moveaxis(np.asarray(losses, dtype=float), axis, -1)
    s = values.shape[-1]
    if s == 0:
        raise ValueError("cvar needs at least one sample")
    worst_first = -np.sort(-values, axis=-1)
    mass = alpha * s
    whole = int(np.floor(mass + 1e-12))
    whole = min(whole, s)
    total = worst_first[..., :whole].sum(axis=-1)
    frac = mass - whole
    if whole < s and frac > 1e-12:
        total = total + frac * worst_first[..., whole]
    return np.asarray(total / mass, dtype=float)


def hit_kernel(d2: np.ndarray, contact_m: float, band_m: float) -> np.ndarray:
    """Collision loss of a squared centre distance: 1 at contact, decaying to 0 over ``band_m``."""
    if band_m <= 0.0:
        return (d2 < contact_m * contact_m).astype(d2.dtype)
    d = np.sqrt(d2)
    return np.clip((contact_m + band_m - d) / band_m, 0.0, 1.0) ** 2


def pairwise_max_loss(
    cand_xy: np.ndarray,
    other_xy: np.ndarray,
    contact_m: float,
    band_m: float,
    weight: np.ndarray | None = None,
    block: int = 5,
) -> np.ndarray:
    """Worst per-step kernel loss of every (candidate, other trajectory) pair.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        other_xy: ``(M, T, 2)`` [m] positions of the other agents' samples at the same times.
        contact_m: centre distance of contact [m].
        band_m: width of the decaying band beyond contact [m].
        weight: ``(N, T)`` per-step weight of a candidate's conflicts (None: 1).
        block: steps per pruning block; pairs whose block bounding boxes lie
            farther apart than ``contact_m + band_m`` are skipped (loss 0 there).

    Returns:
        ``(N, M)`` ``max_t weight[n, t] * kernel(|cand[n, t] - other[m, t]|)``.
    """
    n, t_steps, _ = cand_xy.shape
    m = other_xy.shape[0]
    loss = np.zeros((n, m), dtype=np.float32)
    if n == 0 or m == 0:
        return loss
    reach = contact_m + band_m
    cand32 = np.asarray(cand_xy, dtype=np.float32)
    other32 = np.asarray(other_xy, dtype=np.float32)
    w32 = None if weight is None else np.asarray(weight, dtype=np.float32)
    for start in range(0, t_steps, block):
        sl = slice(start, min(start + block, t_steps))
        cb, ob = cand32[:, sl], other32[:, sl]
        c_lo, c_hi = cb.min(axis=1) - reach, cb.max(axis=1) + reach
        o_lo, o_hi = ob.min(axis=1), ob.max(axis=1)
        # Sweep in x first (cheap reject), then y, on the (N, M) grid of pairs.
        near = (c_lo[:, None, 0] <= o_hi[None, :, 0]) & (c_hi[:, None, 0] >= o_lo[None, :, 0])
        near &= (c_lo[:, None, 1] <= o_hi[None, :, 1]) & (c_hi[:, None, 1] >= o_lo[None, :, 1])
        ci, oi = np.nonzero(near)
        if ci.size == 0:
            continue
        diff = cb[ci] - ob[oi]
        d2 = np.einsum("ktj,ktj->kt", diff, diff)
        val = hit_kernel(d2, contact_m, band_m)
        if w32 is not None:
            val *= w32[ci, sl]
        best = val.max(axis=1)
        loss[ci, oi] = np.maximum(loss[ci, oi], best)
    return loss


def human_collision_probs(
    cand_xy: np.ndarray,
    samples_W: np.ndarray,
    contact_m: np.ndarray,
    band_m: float,
    alpha_coll: float,
) -> np.ndarray:
    """p_coll^i for every candidate and tracked human: CVaR over the human's samples.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        samples_W: ``(H, S, T, 2)`` [m] predicted samples.
        contact_m: ``(H,)`` [m] contact distance (robot radius + human radius).
        band_m: soft band beyond contact [m] (personal space).
        alpha_coll: CVaR level over the S samples.

    Returns:
        ``(N, H)`` in [0, 1].
    """
    n = cand_xy.shape[0]
    h, s = samples_W.shape[:2]
    if h == 0:
        return np.zeros((n, 0))
    out = np.empty((n, h))
    # Humans share contact distances in practice; group them to batch the pair search.
    for radius in np.unique(contact_m):
        idx = np.nonzero(contact_m == radius)[0]
        flat = samples_W[idx].reshape(idx.size * s, samples_W.shape[2], 2)
        loss = pairwise_max_loss(cand_xy, flat, float(radius), band_m)
        out[:, idx] = cvar(loss.reshape(n, idx.size, s), alpha_coll, axis=-1)
    return out


def sample_hypothetical_humans(
    frontier_W: np.ndarray,
    normal_W: np.ndarray,
    count: int,
    top_speed_mps: float,
    min_speed_fraction: float,
    spread_rad: float,
    horizon_steps: int,
    dt_s: float,
    cell_m: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Psi: hypothetical humans entering the seen region, rolled forward at constant velocity.

    Entry points are frontier cells drawn uniformly (jittered within the cell);
    headings are the inward normal turned by a uniform angle in
    ``[-spread, spread]``; speeds are uniform in ``[min_fraction, 1] * top speed``.

    Returns:
        ``(P, T, 2)`` [m] positions at steps 1..T (P = 0 when there is no frontier).
    """
    f = frontier_W.shape[0]
    if f == 0 or count == 0:
        return np.zeros((0, horizon_steps, 2))
    pick = rng.integers(0, f, size=count)
    start = frontier_W[pick] + rng.uniform(-0.5, 0.5, size=(count, 2)) * cell_m
    base = np.arctan2(normal_W[pick, 1], normal_W[pick, 0])
    heading = base + rng.uniform(-spread_rad, spread_rad, size=count)
    speed = top_speed_mps * rng.uniform(min_speed_fraction, 1.0, size=count)
    vel = np.stack([np.cos(heading), np.sin(heading)], axis=1) * speed[:, None]
    times = dt_s * np.arange(1, horizon_steps + 1)
    return start[:, None, :] + vel[:, None, :] * times[None, :, None]


def unseen_risk(
    cand_xy: np.ndarray,
    cand_speed: np.ndarray,
    psi_W: np.ndarray,
    contact_m: float,
    band_m: float,
    v_ref_mps: float,
    time_constant_s: float,
    dt_s: float,
    alpha_peek: float,
    eps_peek: float,
) -> tuple[np.ndarray, np.ndarray]:
    """rho for every candidate, and the CVaR it came from.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        cand_speed: ``(N, T)`` [m/s] candidate speeds at the same steps.
        psi_W: ``(P, T, 2)`` [m] hypothetical-human rollouts.
        contact_m: robot radius + hypothetical human radius [m].
        band_m: soft band beyond contact [m].
        v_ref_mps: speed at which a conflict costs its full loss (the robot's top speed).
        time_constant_s: conflicts at time t weigh ``exp(-t / tau)``.
        dt_s: step [s].
        alpha_peek, eps_peek: CVaR level and tolerance.

    Returns:
        ``(rho (N,), cvar (N,))``.
    """
    n, t_steps = cand_speed.shape
    if psi_W.shape[0] == 0:
        zeros = np.zeros(n)
        return zeros, zeros
    times = dt_s * np.arange(1, t_steps + 1)
    speed_factor = np.clip(cand_speed / max(v_ref_mps, 1e-6), 0.0, None) ** 2
    weight = speed_factor * np.exp(-times / time_constant_s)[None, :]
    loss = pairwise_max_loss(cand_xy, psi_W, contact_m, band_m, weight=weight)
    risk = cvar(loss, alpha_peek, axis=-1)
    return np.maximum(0.0, risk - eps_peek), risk
