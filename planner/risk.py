"""Risk terms: sample CVaR, hypothetical humans Psi.

Implements the risk side of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways" (§IV); the
tracked humans' p_coll^i lives with its critic, ``planner.critics.observed_humans.risk``:

- ``cvar``: the sample conditional value-at-risk of Rockafellar & Uryasev
  (2000), ``CVaR_alpha(L) = min_z z + E[(L - z)+] / alpha``: for S equally likely
  samples it is the mean of the worst ``alpha * S`` of them, the boundary sample
  counted fractionally. alpha = 1 is the mean; small alpha looks at the worst
  cases (Majumdar & Pavone 2020 argue for CVaR as the risk metric in robotics).
- ``sample_hypothetical_humans``: Psi, humans that may enter the seen region
  from the frontier, sampled uniformly along it with headings around the
  inward normal and speeds up to the human top speed, rolled forward at
  constant velocity; a human that would walk into a wall stops at its last
  free position (and still counts as a sample).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from planner.fast import base as kernels
from planner.fast import risk as fast
from planner.mapping import LocalMap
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
    elif kernels.compiled():  # scipy's transform below, cell for cell and tie for tie, compiled
        reach_m = top_speed_mps * horizon_steps * dt_s
        rows, cols, near_rows, near_cols = fast.unseen_in_reach_m(
            local.visible, local.occupied, local.unknown, res, reach_m
        )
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
    unit = vel / np.maximum(speed, 1e-9)[:, None]
    if kernels.compiled():  # the (P, T) part below, the same arithmetic in one compiled loop
        g = local.grid
        return start, fast.straight_walks(start, unit, speed, dt_s, horizon_steps, local.clearance_m,
                                          g.origin_x_m, g.origin_y_m, g.resolution_m)
    times = dt_s * np.arange(1, horizon_steps + 1)
    travel = speed[:, None] * times[None, :]  # (P, T) [m]
    free_m = free_run_m(local, start, unit, float(travel[:, -1].max()))
    travel = np.minimum(travel, free_m[:, None])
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
