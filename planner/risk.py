"""Risk terms: sample CVaR, collision losses against sampled humans, hypothetical humans Psi.

Implements the risk side of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV):

- ``cvar``: the sample conditional value-at-risk of Rockafellar & Uryasev
  (2000), ``CVaR_alpha(L) = min_z z + E[(L - z)+] / alpha``: for S equally likely
  samples it is the mean of the worst ``alpha * S`` of them, the boundary sample
  counted fractionally. alpha = 1 is the mean; small alpha looks at the worst
  cases (Majumdar & Pavone 2020 argue for CVaR as the risk metric in robotics).
- ``human_risk_terms``: p_coll^i against each tracked human's predicted
  samples, and the contact-only CVaR, from the pairwise kernels of
  ``planner.closest_approach``.
- ``sample_hypothetical_humans``: Psi, humans that may enter the seen region
  from the frontier, sampled uniformly along it with headings around the
  inward normal and speeds up to the human top speed, rolled forward at
  constant velocity; a human that would walk into a wall stops at its last
  free position (and still counts as a sample).
- ``unseen_risk``: rho = max(0, CVaR_alpha_peek(loss over Psi) - eps_peek), where
  a conflict weighs ``(v / v_max)^2`` (the robot's speed at the conflict, so a
  slow peek is cheap and a blind fast pass is expensive) times
  ``exp(-t / tau)`` (a later conflict leaves time to see and react).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from planner.closest_approach import (
    closest_approach_parts,
    closest_approach_pruned,
    hit_kernel,
    min_d2_from_parts,
    pairwise_max_loss,
    reachable,
)
from planner.fast import base as kernels
from planner.fast import risk as fast
from planner.mapping import LocalMap
from planner.primitives import SharedPrefix
from planner.state import GridSpec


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
    mass = alpha * s
    whole = min(int(np.floor(mass + 1e-12)), s)
    frac = mass - whole
    if whole >= s:
        return np.asarray(values.mean(axis=-1), dtype=float)
    # After partitioning, the `whole` largest values sit above index s - whole - 1,
    # which holds the next largest: the boundary sample counted with weight `frac`.
    part = np.partition(values, s - whole - 1, axis=-1)
    total = part[..., s - whole :].sum(axis=-1)
    if frac > 1e-12:
        total = total + frac * part[..., s - whole - 1]
    return np.asarray(total / mass, dtype=float)


def human_collision_probs(
    cand_xy: np.ndarray,
    samples_W: np.ndarray,
    contact_m: np.ndarray,
    band_m: float,
    alpha_coll: float,
    prefix: SharedPrefix | None = None,
    band_weight: np.ndarray | None = None,
    human_weight: np.ndarray | None = None,
) -> np.ndarray:
    """p_coll^i for every candidate and tracked human: CVaR over the human's samples.

    The first output of ``human_risk_terms``; see there for the arguments.

    Returns:
        ``(N, H)`` in [0, 1].
    """
    return human_risk_terms(
        cand_xy, samples_W, contact_m, band_m, alpha_coll, prefix, band_weight, human_weight
    )[0]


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
    if h == 0:
        return np.zeros((n, 0)), np.zeros((n, 0))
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
    """``planner.risk.human_risk_terms`` (same arguments; ``band_m > 0``) by the pruned, fused loop.

    The fast path of the tracked-human risk: drops the sampled trajectories that stay farther than
    the reach plus ``planner.closest_approach.PRUNE_MARGIN_M`` from the box around all candidates at
    every step (their pairs' kernels are exactly 0 in the reference: the 1 cm margin covers the
    float32 rounding of its squared distances, about 1e-5 m^2), forms the closest approach of the
    rest exactly as the reference does, and fuses everything after it into one compiled loop
    (``planner.fast.risk.human_risk``).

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
    walls: Sequence[tuple[GridSpec, np.ndarray]] = (),
) -> np.ndarray:
    """Psi: hypothetical humans entering the seen region, rolled forward at constant velocity.

    Entry points are frontier cells drawn uniformly (jittered within the cell);
    headings are the inward normal turned by a uniform angle in
    ``[-spread, spread]``; speeds are uniform in ``[min_fraction, 1] * top speed``.
    With ``walls``, a human that would walk into an occupied cell stops at its
    last free position and stays there (``stop_at_walls``): it is kept, so the
    CVaR over Psi always has ``count`` samples.

    Args:
        walls: occupancy layers ``(grid, occupied (rows, cols) bool)``, e.g. the
            local map's and the whole static map's; empty: free rollouts.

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
    free = start[:, None, :] + vel[:, None, :] * times[None, :, None]
    if not walls:
        return free
    return stop_at_walls(start, free, walls)


def stop_at_walls(
    start_W: np.ndarray, path_W: np.ndarray, walls: Sequence[tuple[GridSpec, np.ndarray]]
) -> np.ndarray:
    """Straight-line rollouts that stop at the first occupied cell on their way.

    Each step's segment is checked at points at most half a cell apart, so a
    straight wall one cell thick is not stepped over. From the first occupied point on, the
    rollout stays at the last free point before it. A point is occupied when
    some layer that covers it says so (outside a layer's grid, that layer says
    nothing: a local window ends there, not a wall).

    Args:
        start_W: ``(P, 2)`` [m] positions at step 0.
        path_W: ``(P, T, 2)`` [m] positions at steps 1..T.
        walls: occupancy layers ``(grid, occupied (rows, cols) bool)``.

    Returns:
        ``(P, T, 2)`` [m] the stopped rollouts (``path_W`` where nothing is in the way).
    """
    p, t_steps, _ = path_W.shape
    if p == 0 or t_steps == 0:
        return path_W
    prev = np.concatenate([start_W[:, None, :], path_W[:, :-1]], axis=1)  # (P, T, 2)
    longest = float(np.sqrt(((path_W - prev) ** 2).sum(-1)).max())
    cell_m = min(grid.resolution_m for grid, _ in walls)
    sub = max(1, int(np.ceil(longest / (0.5 * cell_m))))
    frac = np.arange(1, sub + 1) / sub  # (K,)
    # fine points: (P, T, K, 2), flattened in time order to (P, T*K, 2)
    fine = prev[:, :, None, :] + (path_W - prev)[:, :, None, :] * frac[None, None, :, None]
    fine = fine.reshape(p, t_steps * sub, 2)
    hit = np.zeros(fine.shape[:2], dtype=bool)
    for grid, occupied in walls:
        row, col = grid.world_to_cell(fine)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        hit[inside] |= np.asarray(occupied, dtype=bool)[row[inside], col[inside]]
    blocked = hit.any(axis=1)
    if not blocked.any():
        return path_W
    first = np.where(blocked, hit.argmax(axis=1), t_steps * sub)  # first occupied fine index
    # the last free point: the fine point before the first hit (the start for a hit at 0)
    last_free = np.where(
        (first > 0)[:, None], fine[np.arange(p), np.maximum(first - 1, 0)], start_W
    )
    step_end = (np.arange(t_steps) + 1) * sub - 1  # fine index of each step's end point
    stopped = step_end[None, :] >= first[:, None]  # (P, T)
    return np.where(stopped[..., None], last_free[:, None, :], path_W)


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
    prefix: SharedPrefix | None = None,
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
        prefix: candidates known to coincide over their first steps.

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
    loss = pairwise_max_loss(cand_xy, psi_W, contact_m, band_m, weight=weight, prefix=prefix)
    risk = cvar(loss, alpha_peek, axis=-1)
    return np.maximum(0.0, risk - eps_peek), risk


def nearest_cells(target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared distance [cells^2] to the nearest ``True`` cell of ``target``, and that cell.

    Args:
        target: ``(rows, cols)`` bool.

    Returns:
        ``(d2, row, col)``, each ``(rows, cols)`` int64; -1 everywhere when ``target`` has no
        ``True`` cell. Without numba, scipy's transform (its ties); with it, the compiled exact
        transform of ``planner.fast.risk`` (the same distances, ties broken the envelope's way).
    """
    target = np.ascontiguousarray(target, dtype=np.bool_)
    if not target.any():
        full = np.full(target.shape, -1, dtype=np.int64)
        return full, full.copy(), full.copy()
    if kernels.numba is None:
        _, (row, col) = ndimage.distance_transform_edt(~target, return_indices=True)
        r_idx, c_idx = np.indices(target.shape)
        return (row - r_idx) ** 2 + (col - c_idx) ** 2, row, col
    return fast.nearest_cells(target)


def unseen_in_reach(
    visible: np.ndarray, occupied: np.ndarray, unknown: np.ndarray, reach_cells: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unknown cells within ``reach_cells`` of a seen free cell, and that nearest seen free cell.

    Args:
        visible, occupied, unknown: ``(rows, cols)`` bool layers of a ``planner.mapping.LocalMap``.
        reach_cells: the reach [cells]; a cell is in reach when its squared distance [cells^2]
            is at most ``reach_cells ** 2``.

    Returns:
        ``(row, col, near_row, near_col)``, each ``(K,)`` int64, in ``np.nonzero``'s (row-major)
        order; empty when no cell is seen and free.
    """
    if kernels.numba is None:
        seen_free = visible & ~occupied
        if not seen_free.any():
            none = np.zeros(0, dtype=np.int64)
            return none, none, none, none
        d2, near_row, near_col = nearest_cells(seen_free)
        row, col = np.nonzero(unknown & (d2 <= reach_cells**2))
        return row, col, near_row[row, col], near_col[row, col]
    return fast.unseen_in_reach(visible, occupied, unknown, reach_cells)


def sample_unseen_humans(
    local: LocalMap,
    eye_W: np.ndarray,
    count: int,
    top_speed_mps: float,
    min_speed_fraction: float,
    spread_rad: float,
    horizon_steps: int,
    dt_s: float,
    rng: np.random.Generator,
    toward_eye_fraction: float = 0.5,
    compiled_transform: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Psi of the visibility-aware rho: hypothetical humans *in* unseen free space.

    Start cells are drawn uniformly (so by area) among the unknown free cells
    of the local window from which a human at the top speed reaches the seen
    region within the horizon (straight-line distance to the nearest seen
    free cell), jittered within the cell. Each walks into the seen region:
    a ``toward_eye_fraction`` of them towards the robot's eye (the way an
    oncoming walker hidden behind a slow one comes), the others towards their
    nearest seen cell (out of a door, round a corner); headings turned by a
    uniform angle in ``[-spread, spread]``, speeds uniform in
    ``[min_fraction, 1] * top speed``, constant velocity, stopped half a cell
    before the first wall on the way (``free_run_m``).

    ``compiled_transform``: the distance to the nearest seen free cell comes from
    ``unseen_in_reach`` (the ``distilled`` guard) instead of scipy's
    transform: the same exact distances, compared with the reach in whole cells squared
    (``d2 <= (reach / res)^2``, where scipy's metres may round the other way at exactly
    the reach), and ties between equally near seen cells broken the other way; the walk
    from the same draws is ``planner.fast.risk.psi_walks``'s compiled loop (the same
    arithmetic).

    Returns:
        ``(start (P, 2), path (P, T, 2))`` [m]; P = 0 when no unseen free cell is in reach.
    """
    empty = (np.zeros((0, 2)), np.zeros((0, horizon_steps, 2)))
    if count == 0:
        return empty
    res = local.grid.resolution_m
    if compiled_transform:
        reach_cells = top_speed_mps * horizon_steps * dt_s / res
        rows, cols, near_rows, near_cols = unseen_in_reach(local.visible, local.occupied, local.unknown, reach_cells)
    else:
        seen_free = local.visible & ~local.occupied
        if not local.unknown.any() or not seen_free.any():
            return empty
        dist_m, nearest = ndimage.distance_transform_edt(~seen_free, sampling=res, return_indices=True)
        reach = local.unknown & (dist_m <= top_speed_mps * horizon_steps * dt_s)
        rows, cols = np.nonzero(reach)
        near_rows, near_cols = nearest[0][rows, cols], nearest[1][rows, cols]
    if rows.size == 0:
        return empty
    pick = rng.integers(0, rows.size, size=count)
    # The draws, in this order: the offset within the start cell, the aim, the turn, the speed.
    jitter = rng.uniform(-0.5, 0.5, size=(count, 2))
    toward = rng.random(count) < toward_eye_fraction
    turn = rng.uniform(-spread_rad, spread_rad, size=count)
    fraction = rng.uniform(min_speed_fraction, 1.0, size=count)
    cells = (rows[pick], cols[pick], near_rows[pick], near_cols[pick])
    return _psi_walks(local, eye_W, cells, jitter, toward, turn, fraction, top_speed_mps, horizon_steps, dt_s,
                      compiled=compiled_transform and kernels.numba is not None)


def _psi_walks(
    local: LocalMap,
    eye_W: np.ndarray,
    cells: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    jitter: np.ndarray,
    toward: np.ndarray,
    turn_rad: np.ndarray,
    speed_fraction: np.ndarray,
    top_speed_mps: float,
    horizon_steps: int,
    dt_s: float,
    *,
    compiled: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """``(start (P, 2), path (P, T, 2))`` [m] of ``sample_unseen_humans``'s walkers from their drawn
    ``cells`` (start row and column, nearest seen row and column) and noise, in numpy; with
    ``compiled``, the same walk in one compiled loop (the guard's, ``planner.fast.risk.psi_walks``)."""
    if compiled:
        g = local.grid
        return fast.psi_walks(
            *cells, jitter, toward, turn_rad, speed_fraction, np.asarray(eye_W, dtype=float), g.origin_x_m,
            g.origin_y_m, g.resolution_m, top_speed_mps, dt_s, horizon_steps, local.clearance_m,
        )
    start_row, start_col, near_row, near_col = cells
    res = local.grid.resolution_m
    xs, ys = local.grid.cell_centres()
    start = np.stack([xs[start_col], ys[start_row]], axis=1) + jitter * res
    to_seen = np.stack([xs[near_col], ys[near_row]], axis=1) - start
    to_eye = np.asarray(eye_W, dtype=float)[None, :] - start
    aim = np.where(toward[:, None], to_eye, to_seen)
    heading = np.arctan2(aim[:, 1], aim[:, 0]) + turn_rad
    speed = speed_fraction * top_speed_mps
    vel = np.stack([np.cos(heading), np.sin(heading)], axis=1) * speed[:, None]
    times = dt_s * np.arange(1, horizon_steps + 1)
    travel = speed[:, None] * times[None, :]  # (P, T) [m]
    free_m = free_run_m(local, start, vel / np.maximum(speed, 1e-9)[:, None], float(travel[:, -1].max()))
    travel = np.minimum(travel, free_m[:, None])
    unit = vel / np.maximum(speed, 1e-9)[:, None]
    return start, start[:, None, :] + unit[:, None, :] * travel[..., None]


def free_run_m(
    local: LocalMap, start_W: np.ndarray, unit_W: np.ndarray, limit_m: float, max_strides: int = 24
) -> np.ndarray:
    """``(P,)`` [m] how far each straight walk from ``start_W`` along ``unit_W`` stays clear of walls.

    Sphere tracing on the window's clearance (distance to the nearest occupied
    cell): each stride is the clearance where the walker stands less 1.5 cells, which
    cannot cross a wall; a walk ends within 1.5 cells of one, or at the window's
    edge (beyond it no candidate is in reach), or at ``limit_m``. A walk that
    grazes a wall for more than ``max_strides`` strides stops where it got to
    (short of the wall, never through it).
    """
    grid, clearance = local.grid, local.clearance_m
    if kernels.compiled():  # the same strides, one walker at a time, compiled
        return fast.free_run_m(
            start_W, unit_W, clearance, grid.origin_x_m, grid.origin_y_m, grid.resolution_m, limit_m, max_strides
        )
    # Clearance is measured between cell centres: a point anywhere in its cell is at least this
    # much (half a diagonal, plus half a cell to the wall cell's edge) closer to the wall's surface.
    stop_m = 1.5 * grid.resolution_m
    s = np.zeros(start_W.shape[0])
    live = np.ones(start_W.shape[0], dtype=bool)
    for _ in range(max_strides):
        idx = np.flatnonzero(live)
        if idx.size == 0:
            break
        pos = start_W[idx] + unit_W[idx] * s[idx, None]
        row, col = grid.world_to_cell(pos)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        gap = np.zeros(idx.size)
        gap[inside] = clearance[row[inside], col[inside]] - stop_m
        done = gap <= 0.25 * grid.resolution_m
        s[idx[~done]] = np.minimum(s[idx[~done]] + gap[~done], limit_m)
        live[idx[done]] = False
        live[idx[s[idx] >= limit_m]] = False
    return s
