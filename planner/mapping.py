"""Local costmap, visibility and frontier around the robot.

The mapping stage of the planner of Sharma & How, "Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways"
(§IV): inside a window around the robot, the known static map plus the laser
returns that no tracked human explains give an occupancy grid; scipy's
Euclidean distance transform turns it into clearance, and the costmap is
lethal (1) within the robot radius and decays over an inflation band beyond
it. The visibility map Y(t) splits free space into seen and unseen cells; the
frontier is the seen free cells that touch unseen free space, with an inward
normal (pointing into the seen region) down the gradient of the unseen-cell
indicator. Hypothetical humans (planner.risk) enter from there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.fast import base as kernels
from planner.fast import mapping as fast
from planner.state import GridSpec, HumanTrack, Observation


@dataclass(frozen=True)
class LocalMap:
    """The robot's local window at one tick.

    Attributes:
        grid: geometry of the window arrays.
        occupied: ``(rows, cols)`` bool, static map plus unexplained laser hits.
        clearance_m: ``(rows, cols)`` [m] distance to the nearest occupied cell.
        cost: ``(rows, cols)`` in [0, 1], the static collision probability p_coll^0 per cell.
        visible: ``(rows, cols)`` bool, Y(t) in the window.
        unknown: ``(rows, cols)`` bool, free cells not seen (and not explained by a track).
        frontier_W: ``(F, 2)`` [m] centres of seen free cells bordering unknown space.
        frontier_normal_W: ``(F, 2)`` unit inward normals (into the seen region).
    """

    grid: GridSpec
    occupied: np.ndarray
    clearance_m: np.ndarray
    cost: np.ndarray
    visible: np.ndarray
    unknown: np.ndarray
    frontier_W: np.ndarray
    frontier_normal_W: np.ndarray


def window_grid(obs: Observation, bounds_W: tuple[float, float, float, float], resolution_m: float) -> GridSpec:
    """A grid of cell size ``resolution_m`` over ``(x_lo, x_hi, y_lo, y_hi)``, cut to the map.

    When the map has the same cell size, the window snaps to the map's cells so
    that resampling is a plain slice.
    """
    g = obs.grid
    x_lo = max(bounds_W[0], g.origin_x_m)
    x_hi = min(bounds_W[1], g.origin_x_m + g.cols * g.resolution_m)
    y_lo = max(bounds_W[2], g.origin_y_m)
    y_hi = min(bounds_W[3], g.origin_y_m + g.rows * g.resolution_m)
    if abs(g.resolution_m - resolution_m) < 1e-9:
        x_lo = g.origin_x_m + np.floor((x_lo - g.origin_x_m) / resolution_m) * resolution_m
        y_lo = g.origin_y_m + np.floor((y_lo - g.origin_y_m) / resolution_m) * resolution_m
    cols = max(1, int(np.ceil((x_hi - x_lo) / resolution_m - 1e-9)))
    rows = max(1, int(np.ceil((y_hi - y_lo) / resolution_m - 1e-9)))
    return GridSpec(float(x_lo), float(y_lo), resolution_m, rows, cols)


def _snapped_window(values: np.ndarray, src: GridSpec, grid: GridSpec, outside: float | bool) -> np.ndarray:
    """``values`` (on ``src``'s cells) on the window ``grid``, whose cells are ``src``'s; ``outside`` off the map
    (bool layers stay bool, anything else comes out float64)."""
    out: np.ndarray = np.full((grid.rows, grid.cols), outside, dtype=np.bool_ if values.dtype == np.bool_ else np.float64)
    c0 = int(round((grid.origin_x_m - src.origin_x_m) / src.resolution_m))
    r0 = int(round((grid.origin_y_m - src.origin_y_m) / src.resolution_m))
    rs, re_ = max(r0, 0), min(r0 + grid.rows, src.rows)
    cs, ce = max(c0, 0), min(c0 + grid.cols, src.cols)
    if rs < re_ and cs < ce:
        out[rs - r0 : re_ - r0, cs - c0 : ce - c0] = values[rs:re_, cs:ce]
    return out


def _resample(obs: Observation, grid: GridSpec, layer: np.ndarray, outside: bool) -> np.ndarray:
    """An observation layer at the window's cells (nearest cell; outside the map: ``outside``)."""
    src = obs.grid
    if abs(src.resolution_m - grid.resolution_m) < 1e-9:
        return _snapped_window(layer, src, grid, outside)
    out = np.full((grid.rows, grid.cols), outside, dtype=bool)
    xs, ys = grid.cell_centres()
    col = np.floor((xs - src.origin_x_m) / src.resolution_m).astype(np.int64)
    row = np.floor((ys - src.origin_y_m) / src.resolution_m).astype(np.int64)
    col_ok = (col >= 0) & (col < src.cols)
    row_ok = (row >= 0) & (row < src.rows)
    inner = layer[np.ix_(np.clip(row, 0, src.rows - 1), np.clip(col, 0, src.cols - 1))]
    mask = row_ok[:, None] & col_ok[None, :]
    out[mask] = inner[mask]
    return out


def window_around(xy_W: np.ndarray, margin_m: float) -> tuple[float, float, float, float]:
    """Bounds ``(x_lo, x_hi, y_lo, y_hi)`` of points ``(..., 2)`` [m] grown by ``margin_m``."""
    pts = np.asarray(xy_W, dtype=float)
    x, y = pts[..., 0], pts[..., 1]  # one reduction per coordinate: no copy of a strided view
    return float(x.min()) - margin_m, float(x.max()) + margin_m, float(y.min()) - margin_m, float(y.max()) + margin_m


def track_disc_mask(tracks: Sequence[HumanTrack], grid: GridSpec, margin_m: float) -> np.ndarray:
    """``(rows, cols)`` bool: the cells whose centre lies within ``radius + margin`` of a tracked human."""
    mask = np.zeros((grid.rows, grid.cols), dtype=bool)
    if not tracks:
        return mask
    xs, ys = grid.cell_centres()
    if kernels.compiled():  # the same cells, compiled
        centres = np.array([[float(t.position_W[0]), float(t.position_W[1])] for t in tracks])
        return fast.disc_mask(xs, ys, centres, np.array([t.radius_m + margin_m for t in tracks]), mask)
    for track in tracks:
        r = track.radius_m + margin_m
        px, py = float(track.position_W[0]), float(track.position_W[1])
        c0, c1 = np.searchsorted(xs, [px - r, px + r])
        r0, r1 = np.searchsorted(ys, [py - r, py + r])
        if c0 >= c1 or r0 >= r1:
            continue
        dx = xs[c0:c1][None, :] - px
        dy = ys[r0:r1][:, None] - py
        mask[r0:r1, c0:c1] |= dx * dx + dy * dy <= r * r
    return mask


def unexplained_laser(obs: Observation, margin_m: float) -> np.ndarray:
    """Laser hits ``(N, 2)`` [m] farther than ``radius + margin`` from every tracked human."""
    hits = np.asarray(obs.laser_W, dtype=float).reshape(-1, 2)
    if hits.size == 0 or not obs.tracks:
        return hits
    centres = np.stack([np.asarray(t.position_W, dtype=float) for t in obs.tracks])
    radii = np.array([t.radius_m for t in obs.tracks]) + margin_m
    if kernels.compiled():  # the same squared distances and test, hit by hit, compiled
        return hits[fast.far_from_all(hits, centres, radii**2)]
    d2 = ((hits[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    return hits[np.all(d2 > radii[None, :] ** 2, axis=1)]


class StaticClearance:
    """Clearance of the static map, computed once per map and sliced per window.

    The known map does not change between ticks, so its distance transform is
    kept; ``build_local_map`` only recomputes one when laser hits show an
    obstacle the map does not have.
    """

    def __init__(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._clearance: np.ndarray | None = None
        self._cost_key: tuple[object, ...] | None = None
        self._cost: np.ndarray | None = None
        self._cost_outside = 1.0

    @staticmethod
    def _key_of(obs: Observation) -> tuple[object, ...]:
        occ = np.asarray(obs.static_occupied, dtype=bool)
        return (obs.grid, occ.shape, hash(np.packbits(occ).tobytes()))

    def matches(self, obs: Observation, resolution_m: float) -> bool:
        """Whether the cache can serve windows of ``resolution_m`` for this map (computing it if new)."""
        if abs(obs.grid.resolution_m - resolution_m) >= 1e-9:
            return False
        key = self._key_of(obs)
        if key != self._key:
            occ = np.asarray(obs.static_occupied, dtype=bool)
            self._clearance = np.asarray(
                ndimage.distance_transform_edt(~occ, sampling=obs.grid.resolution_m), dtype=float
            )
            self._key = key
        return True

    def window(self, obs: Observation, grid: GridSpec) -> np.ndarray:
        """The cached clearance on a window snapped to the map's cells (0 outside the map)."""
        assert self._clearance is not None
        return _snapped_window(self._clearance, obs.grid, grid, 0.0)

    def cost_window(
        self, obs: Observation, grid: GridSpec, robot_radius_m: float, inflation_m: float, peak: float
    ) -> np.ndarray:
        """``static_cost_from_clearance`` of ``window(obs, grid)``, from the whole map's cost kept per
        map and arguments: the function is per cell, so the same values (outside the map: its value
        at clearance 0, as ``window``'s zeros give)."""
        assert self._clearance is not None
        key = (self._key, robot_radius_m, inflation_m, peak)
        if key != self._cost_key or self._cost is None:
            self._cost = static_cost_from_clearance(self._clearance, robot_radius_m, inflation_m, peak)
            self._cost_outside = float(static_cost_from_clearance(np.zeros((1, 1)), robot_radius_m, inflation_m, peak)[0, 0])
            self._cost_key = key
        return _snapped_window(self._cost, obs.grid, grid, self._cost_outside)


@dataclass(frozen=True)
class Costmap:
    """The static-collision costmap p_coll^0 of a window.

    Attributes:
        grid: geometry of the arrays.
        occupied: ``(rows, cols)`` bool, static map plus unexplained laser hits.
        clearance_m: ``(rows, cols)`` [m] distance to the nearest occupied cell.
        cost: ``(rows, cols)`` in [0, 1]: 1 in the lethal zone, the band beyond it.
    """

    grid: GridSpec
    occupied: np.ndarray
    clearance_m: np.ndarray
    cost: np.ndarray


def map_bounds(grid: GridSpec) -> tuple[float, float, float, float]:
    """Bounds ``(x_lo, x_hi, y_lo, y_hi)`` [m] of a whole grid (for a window over all of it)."""
    return (grid.origin_x_m, grid.origin_x_m + grid.cols * grid.resolution_m,
            grid.origin_y_m, grid.origin_y_m + grid.rows * grid.resolution_m)


def resample_layer(obs: Observation, grid: GridSpec, layer: np.ndarray, outside: bool) -> np.ndarray:
    """An observation layer ``(rows, cols)`` on another grid (nearest cell; outside the map: ``outside``)."""
    return _resample(obs, grid, np.asarray(layer, dtype=bool), outside)


def _new_obstacle_cells(
    obs: Observation,
    grid: GridSpec,
    occupied: np.ndarray,
    clearance_m: np.ndarray | None,
    resolution_m: float,
    track_margin_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(row, col)`` of the window cells that laser hits no track explains show occupied, where
    ``occupied`` is free and (with the static map's ``clearance_m``) more than 1.5 cells from it."""
    min_clearance_m = 1.5 * resolution_m
    if kernels.compiled():  # the same hits, cells and tests, one compiled loop over the hits
        hits = np.asarray(obs.laser_W, dtype=float).reshape(-1, 2)
        if hits.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        tracks = obs.tracks
        centres = np.array([[float(t.position_W[0]), float(t.position_W[1])] for t in tracks]).reshape(-1, 2)
        radii = np.array([t.radius_m for t in tracks], dtype=float) + track_margin_m
        return fast.new_hit_cells(hits, centres, radii**2, grid.origin_x_m, grid.origin_y_m,
                                  grid.resolution_m, occupied, clearance_m, min_clearance_m)
    hits = unexplained_laser(obs, track_margin_m)
    row, col = grid.world_to_cell(hits[grid.contains(hits)])
    new = ~occupied[row, col]
    if clearance_m is not None:
        new &= clearance_m[row, col] > min_clearance_m
    return row[new], col[new]


def build_costmap(
    obs: Observation,
    bounds_W: tuple[float, float, float, float],
    resolution_m: float,
    inflation_m: float,
    inflation_peak: float,
    track_margin_m: float = 0.25,
    static_clearance: StaticClearance | None = None,
) -> Costmap:
    """The costmap the planner scores rollouts on, in the window ``bounds_W``.

    Args: as ``build_local_map``.
    """
    grid = window_grid(obs, bounds_W, resolution_m)
    occupied = _resample(obs, grid, np.asarray(obs.static_occupied, dtype=bool), outside=True)
    clearance = None
    cached = static_clearance is not None and static_clearance.matches(obs, resolution_m)
    if cached:
        assert static_clearance is not None
        clearance = static_clearance.window(obs, grid)
    # A hit next to a known obstacle is that obstacle's surface; only new ones need a new transform.
    row, col = _new_obstacle_cells(obs, grid, occupied, clearance, resolution_m, track_margin_m)
    if row.size:
        occupied[row, col] = True
        clearance = None
    if clearance is None:
        cached = False
        clearance = np.asarray(ndimage.distance_transform_edt(~occupied, sampling=resolution_m), dtype=float)
    # Half a cell of margin beyond the robot radius. Rollouts are checked at their
    # 0.1 s points in the cell each falls in, and the robot's executed motion differs
    # a little from its rollout (finer physics, its own turn-rate limits); without the
    # margin the robot touched a wall in hallway-50 (1 m/s walkers, seed 0) while its
    # chosen rollout never entered the lethal zone.
    lethal_m = obs.robot_radius_m + 0.5 * resolution_m
    if cached and static_clearance is not None:
        cost = static_clearance.cost_window(obs, grid, lethal_m, inflation_m, inflation_peak)
    else:
        cost = static_cost_from_clearance(clearance, lethal_m, inflation_m, inflation_peak)
    return Costmap(grid=grid, occupied=occupied, clearance_m=clearance, cost=cost)


def _dilate_cross(mask: np.ndarray) -> np.ndarray:
    """``mask`` or any of its 4-neighbours (``scipy.ndimage.binary_dilation`` with the cross, border False)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def _touching_unknown(unknown: np.ndarray) -> np.ndarray:
    """``unknown`` dilated by the 4-neighbour cross: scipy's reference, or the same cells by shifts."""
    if kernels.compiled():
        return _dilate_cross(unknown)
    return np.asarray(ndimage.binary_dilation(unknown, structure=ndimage.generate_binary_structure(2, 1)))


def _unknown_gradient(unknown: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``(F, 2)`` the Sobel gradient ``(d/dcol, d/drow)`` of the unknown-cell indicator at ``(rows, cols)``
    (borders repeated): scipy's on the whole grid, or the compiled loop at those cells only."""
    if kernels.compiled():
        return fast.frontier_gradient(unknown, rows, cols)
    density = unknown.astype(np.float32)
    g_col = ndimage.sobel(density, axis=1, mode="nearest")[rows, cols]
    g_row = ndimage.sobel(density, axis=0, mode="nearest")[rows, cols]
    return np.stack([g_col, g_row], axis=1).astype(float)


def _frontier(grid: GridSpec, unknown: np.ndarray, seen_free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F, 2)`` [m] centres of the seen free cells bordering unknown space and ``(F, 2)`` their inward normals."""
    frontier = seen_free & _touching_unknown(unknown)
    rows, cols = np.nonzero(frontier)
    xs, ys = grid.cell_centres()
    frontier_W = np.stack([xs[cols], ys[rows]], axis=1) if rows.size else np.zeros((0, 2))
    if rows.size:
        # Inward normal: down the Sobel gradient of the unknown-space indicator, at the frontier.
        normal = -_unknown_gradient(unknown, rows, cols)
        norm = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = np.where(norm > 1e-9, normal / np.maximum(norm, 1e-9), 0.0)
    else:
        normal = np.zeros((0, 2))
    return frontier_W, normal


def build_local_map(
    obs: Observation,
    bounds_W: tuple[float, float, float, float],
    resolution_m: float,
    inflation_m: float,
    inflation_peak: float,
    track_margin_m: float = 0.25,
    static_clearance: StaticClearance | None = None,
    costmap: Costmap | None = None,
    frontier: bool = True,
) -> LocalMap:
    """Costmap, visibility and frontier in the window ``bounds_W``.

    Args:
        obs: this tick's observation.
        bounds_W: window ``(x_lo, x_hi, y_lo, y_hi)`` [m] (see ``window_around``).
        resolution_m: window cell size [m].
        inflation_m: width of the decaying band beyond the robot radius [m].
        inflation_peak: band cost at the edge of the lethal zone, in [0, 1].
        track_margin_m: cells and laser hits this close to a tracked body are
            explained by the track (they are the human, not a wall or a hidden space).
        static_clearance: the static map's clearance, computed once (None: from scratch).
        costmap: ``build_costmap`` of these very arguments, when already built (the planner
            builds it first to time the two stages apart).
        frontier: find the frontier and its normals (False: both empty, for a planner none of
            whose critics reads them, as the ``distilled`` guard's).
    """
    if costmap is None:
        costmap = build_costmap(obs, bounds_W, resolution_m, inflation_m, inflation_peak,
                                track_margin_m, static_clearance)
    grid, occupied, clearance, cost = costmap.grid, costmap.occupied, costmap.clearance_m, costmap.cost

    visible = _resample(obs, grid, np.asarray(obs.visible, dtype=bool), outside=False)
    explained = track_disc_mask(obs.tracks, grid, track_margin_m)
    unknown = ~visible & ~occupied & ~explained
    frontier_W, normal = np.zeros((0, 2)), np.zeros((0, 2))
    if frontier:
        frontier_W, normal = _frontier(grid, unknown, visible & ~occupied)
    return LocalMap(
        grid=grid,
        occupied=occupied,
        clearance_m=clearance,
        cost=cost,
        visible=visible,
        unknown=unknown,
        frontier_W=frontier_W,
        frontier_normal_W=normal,
    )


def static_cost_from_clearance(
    clearance_m: np.ndarray, robot_radius_m: float, inflation_m: float, peak: float
) -> np.ndarray:
    """p_coll^0 per cell: 1 within the robot radius, ``peak`` decaying linearly to 0 over the band."""
    cost = np.zeros_like(clearance_m)
    lethal = clearance_m <= robot_radius_m
    cost[lethal] = 1.0
    if inflation_m > 0.0:
        beyond = clearance_m - robot_radius_m
        band = ~lethal & (beyond < inflation_m)
        cost[band] = peak * (1.0 - beyond[band] / inflation_m) ** 2
    return cost


def static_collision_prob(local_map: LocalMap, xy_W: np.ndarray) -> np.ndarray:
    """p_coll^0 of trajectories ``(N, T, 2)`` [m]: the worst costmap value along each.

    Points outside the window count as lethal.
    """
    grid = local_map.grid
    if kernels.compiled() and np.ndim(xy_W) == 3:  # the same cells and maximum, compiled
        return fast.static_collision_prob(xy_W, local_map.cost, grid.origin_x_m, grid.origin_y_m,
                                          grid.resolution_m)
    row, col = grid.world_to_cell(xy_W)
    inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
    values = np.ones(row.shape)
    values[inside] = local_map.cost[row[inside], col[inside]]
    return np.asarray(values.max(axis=-1), dtype=float)
