"""The fail-safe against people from unseen space: a travel-time field and the admissibility test.

Public API (stable; the planner and the safety governor both call it, docs/PLANNER.md "Fail-safe"):

- ``FailsafeLimits``: the plain numbers the test reads (``FailsafeLimits.from_params``).
- ``EmergenceMemory``: which tracked humans were just seen (first, or again after
  ``REAPPEAR_GAP_S`` hidden); ``update(time_s, tracks, hold_s)`` gives their positions,
  sources for ``failsafe_emerged_hold_s``.
- ``travel_time_field(obs, limits, emerged_W)``: ``TravelTimeField``, the lower bound T(p)
  on the time a hidden person can touch the robot's disc centred at p.
- ``contingency_paths(starts, firsts, limits)``: the contingency of each first step (that
  step for one tick, then braking to rest at the braking limit, after 0 and after the
  actuation latency).
- ``check_paths(field, paths, clearance, limits)``: ``Verdict``, which contingencies are
  admissible (``MapClearance.of(obs)``: the static map's occupied squares, for the wall check;
  ``wall_hits(clearance, from, to, need)`` that check alone).
- ``check_motion(obs, command, limits, emerged_W)``: ``MotionVerdict``, the whole test for
  one commanded twist from ``obs.robot`` (the governor's call: a plain observation, the
  robot state in it, the command); its ``contingency`` (``Contingency``) is what to run on
  a hold (``Contingency.command_at(time_s, tick_s)``).
- ``speed_bound_mps(field, robot, limits)``: ``failsafe_v_bound_mps``, the highest speed
  at the robot's pose that passes.
- ``Failsafe``: the planner's per-episode state (emergence memory, map clearance, the field
  of the last observation, the stored contingency).

The test (Pek & Althoff's fail-safe trajectories; Bouraine & Fraichard's passive motion
safety): a hidden person is a disc of ``human_radius_m`` moving at most
``hidden_speed_bound_mps`` through free space, starting at any **source**: the centre of a
disc of that radius holding no visible cell and no occupied cell (a cell is in the disc when
its centre is), or a human just seen (``EmergenceMemory``). T(p) is the earliest time one
can touch the robot's disc at p. A motion is **admissible** iff along its contingency
``T(p(t)) > t`` for every t until the robot is at rest, and the swept disc meets no static
obstacle: no occupied map cell's square comes within the robot's radius of the path between
its rows (exact distances, not cell centres: ``row_segments``, ``wall_hits``). Contact with the
robot at rest is allowed (a motion that never moves passes).

Typical use by a governor (one ``EmergenceMemory`` per episode)::

    limits = FailsafeLimits.from_params(params, v_max_mps, obs.robot_radius_m, obs.brake_mps2)
    emerged = memory.update(obs.time_s, obs.tracks, params.failsafe_emerged_hold_s)
    verdict = check_motion(obs, command, limits, emerged)
    if verdict.admissible:
        stored = verdict.contingency  # run stored.command_at(now, tick) if a later one fails

The grid field is a lower bound of the true T (tested on analytic cases in
tests/planner/test_failsafe.py): distances are 8-connected shortest path lengths on a
``failsafe_resolution_m`` grid with every step scaled by cos(pi/8) (so a grid path is never
longer than the straight segment between its cells' centres), a person passes any cell
holding one free map cell (a point, not a disc: shorter paths than a body can take), free
map-edge cells that are not seen are sources (anyone may stand beyond them), and one
coarse-cell diagonal is taken off every distance
(a source and the robot each lie within half a diagonal of their cells' centres). Distances
beyond what the longest contingency can use are not computed (T = inf there).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from planner.config import PlannerParams
from planner.fast import base as kernels
from planner.fast import failsafe as fast
from planner.mapping import track_disc_mask
from planner.primitives import OMEGA, THETA, Limits, PrimitiveLibrary, V, X, Y, rollout
from planner.state import Command, GridSpec, HumanTrack, Observation, RobotState

__all__ = [
    "REAPPEAR_GAP_S",
    "WALL_HOLD_SLACK_M",
    "WALL_MARGIN_M",
    "Contingency",
    "ContingencyPaths",
    "EmergenceMemory",
    "Failsafe",
    "FailsafeLimits",
    "FailsafeTick",
    "MapClearance",
    "MotionVerdict",
    "TravelTimeField",
    "Verdict",
    "check_motion",
    "check_paths",
    "contingency_paths",
    "first_step",
    "row_segments",
    "speed_bound_mps",
    "speed_bound_mps_reference",
    "travel_time_field",
    "wall_hits",
    "wall_hits_reference",
]

#: A track seen again after at least this long hidden counts as just seen (a source again) [s].
REAPPEAR_GAP_S = 0.5
#: Scale of every grid step: an 8-connected path is at most 1/cos(pi/8) longer than the segment.
GRID_STEP_SCALE = math.cos(math.pi / 8.0)
#: Sub-samples per ``tick_s`` along a contingency.
SUBSTEPS = 4
#: Added to the robot's radius in the wall check: what the robot may drift off a modelled
#: contingency in a tick [m]. The check is exact for the model; the drive is not the model (it
#: ramps its turn rate at its own limit): at R6 ``blind-corner`` seed 1003 a contingency admitted
#: 0.2 mm clear left the robot 0.3 mm into the radius a tick later, and it touched the wall.
WALL_MARGIN_M = 0.005
#: A start already inside the drift margin (the drive left the robot nearer a wall than its
#: contingency was checked for): its paths may stand still or move away, but none may bring the
#: disc nearer the wall than the start's own clearance less this [m] (``wall_radius_m``).
WALL_HOLD_SLACK_M = 1e-4


@dataclass(frozen=True)
class FailsafeLimits:
    """The numbers of the test (SI units).

    Attributes:
        speed_bound_mps: top speed of a hidden person [m/s] (``hidden_speed_bound_mps``).
        human_radius_m: body radius of a hidden person [m].
        robot_radius_m: body radius of the robot [m].
        motion: the robot's limits (its first tick ramps at them; braking at ``a_brake_mps2``,
            the turn rate to 0 at ``omega_acc_max_radps2``).
        latency_s: actuation latency: time from a brake command to braking [s].
        tick_s: how long a command is held before the next one [s].
        resolution_m: cell size of the travel-time field [m].
    """

    speed_bound_mps: float
    human_radius_m: float
    robot_radius_m: float
    motion: Limits
    latency_s: float
    tick_s: float
    resolution_m: float

    @staticmethod
    def from_params(
        params: PlannerParams,
        v_max_mps: float,
        robot_radius_m: float,
        brake_mps2: float | None = None,
        speed_floor_mps: float | None = None,
    ) -> FailsafeLimits:
        """The planner's limits; ``brake_mps2`` (the backend profile's braking limit, when known)
        lowers ``params.a_brake_mps2``, never raises it; ``speed_floor_mps`` (a deploy-time floor,
        e.g. ``PEEKPASS_HIDDEN_SPEED_BOUND_MPS``) raises ``params.hidden_speed_bound_mps``, never
        lowers it."""
        motion = Limits.from_params(params, v_max_mps)
        if brake_mps2 is not None and brake_mps2 < motion.a_brake_mps2:
            motion = dataclasses.replace(motion, a_brake_mps2=float(brake_mps2))
        bound = params.hidden_speed_bound_mps
        if speed_floor_mps is not None:
            bound = max(bound, float(speed_floor_mps))
        return FailsafeLimits(
            speed_bound_mps=bound,
            human_radius_m=params.human_radius_m,
            robot_radius_m=robot_radius_m,
            motion=motion,
            latency_s=params.actuation_latency_s,
            tick_s=params.dt_s,
            resolution_m=params.failsafe_resolution_m,
        )

    @property
    def contact_m(self) -> float:
        """Centre distance at which a person touches the robot [m]."""
        return self.human_radius_m + self.robot_radius_m

    @property
    def longest_contingency_s(self) -> float:
        """The longest a contingency lasts: a tick, the latency, braking from top speed [s]."""
        return self.tick_s + self.latency_s + self.motion.v_max_mps / self.motion.a_brake_mps2

    @property
    def reach_m(self) -> float:
        """The farthest a contingency takes the robot from its start [m]."""
        v = self.motion.v_max_mps
        return v * (self.tick_s + self.latency_s) + v * v / (2.0 * self.motion.a_brake_mps2)

    @property
    def offset_m(self) -> float:
        """Taken off every grid distance: one cell diagonal (source and robot snapped to cell centres) [m]."""
        return math.sqrt(2.0) * self.resolution_m

    @property
    def cap_m(self) -> float:
        """Grid distances beyond this cannot matter to any contingency (T = inf there) [m]."""
        return self.speed_bound_mps * self.longest_contingency_s + self.contact_m + self.offset_m


@dataclass(frozen=True)
class TravelTimeField:
    """T(p): a lower bound on the time a hidden person can touch the robot's disc at p [s].

    Attributes:
        grid: geometry of ``time_s`` (cells of ``FailsafeLimits.resolution_m``).
        time_s: ``(rows, cols)`` float64 [s]; inf where no person gets within the longest
            contingency (or the cell is a wall); 0 where one may touch already.
        sources: ``(rows, cols)`` bool, the grid cells holding a source.
        cap_s: the longest contingency: values up to it are exact lower bounds [s].
    """

    grid: GridSpec
    time_s: np.ndarray
    sources: np.ndarray
    cap_s: float

    def at(self, xy_W: np.ndarray) -> np.ndarray:
        """T at points ``(..., 2)`` [m]; 0 outside the grid (nothing is known there)."""
        row, col = self.grid.world_to_cell(xy_W)
        inside = (row >= 0) & (row < self.grid.rows) & (col >= 0) & (col < self.grid.cols)
        out = np.zeros(row.shape)
        out[inside] = self.time_s[row[inside], col[inside]]
        return out

    def front_W(self, t_s: float = 0.0) -> np.ndarray:
        """``(F, 2)`` [m] centres of the cells on the front ``T = t_s``: reachable by then, with a
        side neighbour that is not (the dashboard's reachable front)."""
        reach = self.time_s <= t_s
        inner = reach.copy()
        inner[1:] &= reach[:-1]
        inner[:-1] &= reach[1:]
        inner[:, 1:] &= reach[:, :-1]
        inner[:, :-1] &= reach[:, 1:]
        rows, cols = np.nonzero(reach & ~inner)
        xs, ys = self.grid.cell_centres()
        return np.stack([xs[cols], ys[rows]], axis=1) if rows.size else np.zeros((0, 2))


class EmergenceMemory:
    """Tracks seen for the first time, or again after ``REAPPEAR_GAP_S`` hidden, and since when."""

    def __init__(self) -> None:
        self._last_seen: dict[int, float] = {}
        self._emerged_at: dict[int, float] = {}
        self._position: dict[int, np.ndarray] = {}
        self._time_s = -math.inf

    def reset(self) -> None:
        """Forget every track (a new episode)."""
        self.__init__()  # type: ignore[misc]

    def update(self, time_s: float, tracks: Sequence[HumanTrack], hold_s: float) -> np.ndarray:
        """Record this tick's tracks; ``(K, 2)`` [m] where the humans just seen are (last seen).

        Idempotent for the same ``time_s``; a time before the last one starts afresh.
        """
        if time_s < self._time_s:
            self.reset()
        self._time_s = time_s
        for track in tracks:
            tid = int(track.track_id)
            last = self._last_seen.get(tid)
            if last is None or time_s - last >= REAPPEAR_GAP_S:
                self._emerged_at[tid] = time_s
            self._last_seen[tid] = time_s
            self._position[tid] = np.asarray(track.position_W, dtype=float).reshape(2)
        keep = [tid for tid, at in self._emerged_at.items() if time_s - at < hold_s]
        for tid in [tid for tid in self._emerged_at if tid not in keep]:
            del self._emerged_at[tid]
        return np.array([self._position[tid] for tid in keep]).reshape(-1, 2)


def _fine_window(obs: Observation, centre_W: np.ndarray | tuple[float, float], half_m: float, block: int) -> tuple[int, int, int, int]:
    """Fine-cell index ranges ``(r0, r1, c0, c1)`` of a window around ``centre_W``, cut to the map
    and aligned to ``block`` cells (the last block may reach past the map's edge)."""
    g = obs.grid
    centre = np.asarray(centre_W, dtype=float)
    x, y = float(centre[0]), float(centre[1])
    if math.isfinite(x) and math.isfinite(y):  # GridSpec.world_to_cell's arithmetic on two scalars
        col = math.floor((x - g.origin_x_m) / g.resolution_m)
        row = math.floor((y - g.origin_y_m) / g.resolution_m)
    else:  # as world_to_cell casts it (no exception in the governor's call)
        row_a, col_a = g.world_to_cell(centre)
        row, col = int(row_a), int(col_a)
    half = int(math.ceil(half_m / g.resolution_m))
    r0 = max(0, (int(row) - half) // block * block)
    c0 = max(0, (int(col) - half) // block * block)
    r1 = max(r0 + block, min(-(-(int(row) + half + 1) // block) * block, -(-g.rows // block) * block))
    c1 = max(c0 + block, min(-(-(int(col) + half + 1) // block) * block, -(-g.cols // block) * block))
    return r0, r1, c0, c1


def _crop(layer: np.ndarray, r0: int, r1: int, c0: int, c1: int, outside: bool) -> np.ndarray:
    """``layer[r0:r1, c0:c1]`` with ``outside`` off its edges."""
    out = np.full((r1 - r0, c1 - c0), outside, dtype=bool)
    rows, cols = layer.shape
    rs, re_, cs, ce = max(r0, 0), min(r1, rows), max(c0, 0), min(c1, cols)
    if rs < re_ and cs < ce:
        out[rs - r0 : re_ - r0, cs - c0 : ce - c0] = layer[rs:re_, cs:ce]
    return out


def _body_cells(tracks: Sequence[HumanTrack], grid: GridSpec) -> np.ndarray:
    """``(rows, cols)`` bool: cells whose centre lies in a tracked human's body."""
    return track_disc_mask(tracks, grid, 0.0)


#: Row and column offsets of the 8 neighbours of a cell, and whether each is diagonal.
_NEIGHBOURS = ((-1, -1, True), (-1, 0, False), (-1, 1, True), (0, -1, False),
               (0, 1, False), (1, -1, True), (1, 0, False), (1, 1, True))


def geodesic_distance_reference(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """Shortest 8-connected path length [m] from any source cell to every cell, scipy's Dijkstra.

    Args:
        passable: ``(rows, cols)`` bool, cells a path may enter (sources outside it are dropped).
        sources: ``(rows, cols)`` bool, cells at distance 0.
        step_m: length of a step to a side neighbour [m].
        diagonal_m: length of a step to a diagonal neighbour [m] (corners may be cut).
        cap_m: distances above this are not computed (inf).

    Returns:
        ``(rows, cols)`` float64, inf where no source is within ``cap_m`` (and on impassable cells).
    """
    rows, cols = passable.shape
    out = np.full((rows, cols), np.inf)
    start = np.flatnonzero((sources & passable).ravel())
    if start.size == 0:
        return out
    index = np.arange(rows * cols).reshape(rows, cols)
    heads, tails, weights = [], [], []
    for dr, dc, diagonal in _NEIGHBOURS:
        r_lo, r_hi = max(0, -dr), rows - max(0, dr)
        c_lo, c_hi = max(0, -dc), cols - max(0, dc)
        both = passable[r_lo:r_hi, c_lo:c_hi] & passable[r_lo + dr : r_hi + dr, c_lo + dc : c_hi + dc]
        heads.append(index[r_lo:r_hi, c_lo:c_hi][both])
        tails.append(index[r_lo + dr : r_hi + dr, c_lo + dc : c_hi + dc][both])
        weights.append(np.full(int(both.sum()), diagonal_m if diagonal else step_m))
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))), shape=(rows * cols, rows * cols)
    )
    dist = csgraph.dijkstra(graph, directed=True, indices=start, min_only=True, limit=cap_m)
    out = np.asarray(dist, dtype=float).reshape(rows, cols)
    out[~passable] = np.inf
    return out


def coarse_layers_reference(
    blocked: np.ndarray, free: np.ndarray, border: np.ndarray, pad: int, block: int, threshold2: float
) -> tuple[np.ndarray, np.ndarray]:
    """The source and passable cells of the coarse grid, from the map's cells.

    Args:
        blocked: ``(R + 2 pad, C + 2 pad)`` bool, cells no hidden body may overlap (seen,
            occupied, tracked bodies), ``pad`` cells beyond the window on every side.
        free: ``(R, C)`` bool, the window's cells that are not occupied.
        border: ``(R, C)`` bool, the window's free cells on the map's edge (sources: anyone may
            stand beyond it).
        pad: the margin of ``blocked`` [cells], at least ``sqrt(threshold2)``.
        block: map cells per coarse cell along each axis (R and C are multiples of it).
        threshold2: a fine cell is a source when every blocked cell centre is farther than
            this squared [cells^2].

    Returns:
        ``(sources, passable)``, each ``(R / block, C / block)`` bool: any of its map cells is
        a source (or a border cell), any is free.
    """
    rows, cols = free.shape
    if blocked.any():
        _, (row, col) = ndimage.distance_transform_edt(~blocked, return_indices=True)
        r_idx, c_idx = np.indices(blocked.shape)
        d2 = (row - r_idx) ** 2 + (col - c_idx) ** 2
        fine = d2[pad : pad + rows, pad : pad + cols] > threshold2
    else:
        fine = np.ones((rows, cols), dtype=bool)
    fine = fine | (border & free)
    shape = (rows // block, block, cols // block, block)
    return np.asarray(fine.reshape(shape).any(axis=(1, 3))), np.asarray(free.reshape(shape).any(axis=(1, 3)))



def geodesic_distance(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """``geodesic_distance_reference``'s distances, by compiled row sweeps (or Dijkstra) on the fast path."""
    if kernels.numba is None or not kernels.compiled():
        return geodesic_distance_reference(passable, sources, step_m, diagonal_m, cap_m)
    return fast.geodesic_distance(passable, sources, step_m, diagonal_m, cap_m)


def coarse_layers(
    blocked: np.ndarray, free: np.ndarray, border: np.ndarray, pad: int, block: int, threshold2: float
) -> tuple[np.ndarray, np.ndarray]:
    """``coarse_layers_reference``'s layers, by one compiled pass on the fast path."""
    if kernels.numba is None or not kernels.compiled():
        return coarse_layers_reference(blocked, free, border, pad, block, threshold2)
    return fast.coarse_layers(blocked, free, border, pad, block, threshold2)


def travel_time_field(
    obs: Observation, limits: FailsafeLimits, emerged_W: np.ndarray | None = None, centre_W: np.ndarray | None = None
) -> TravelTimeField:
    """T(p) around the robot (or ``centre_W``), over every point a contingency can reach.

    Args:
        obs: the tick's observation: ``grid``, ``static_occupied``, ``visible`` and ``tracks``
            (tracked bodies are seen, not hidden space); the window is centred on ``obs.robot``.
        limits: the test's numbers.
        emerged_W: ``(K, 2)`` [m] humans just seen, sources too (``EmergenceMemory.update``).
        centre_W: centre of the window (default: the robot).

    Returns:
        The field on a window of ``limits.resolution_m`` cells aligned with the map's cells,
        ``reach_m + cap_m`` around the centre, cut to the map (whose free edge cells, where not
        seen, are sources: anyone may stand beyond them).
    """
    g = obs.grid
    block = max(1, int(round(limits.resolution_m / g.resolution_m)))
    res = block * g.resolution_m
    centre = (obs.robot.x_m, obs.robot.y_m) if centre_W is None else np.asarray(centre_W, dtype=float)
    r0, r1, c0, c1 = _fine_window(obs, centre, limits.reach_m + limits.cap_m + res, block)
    # Sources, on the map's cells: a disc of the person's radius holds no blocked cell centre.
    # Snapping a true source to its cell's centre moves it by half a cell diagonal, hence the threshold.
    pad = int(math.ceil(limits.human_radius_m / g.resolution_m)) + 1
    threshold = max(0.0, limits.human_radius_m / g.resolution_m - math.sqrt(0.5))
    grid = GridSpec(g.origin_x_m + c0 * g.resolution_m, g.origin_y_m + r0 * g.resolution_m, res,
                    (r1 - r0) // block, (c1 - c0) // block)
    step = GRID_STEP_SCALE * res
    if kernels.numba is not None and kernels.compiled():
        # The same cells and sums in one compiled call (the numpy path below is its reference).
        if emerged_W is not None and len(emerged_W):
            emerged = grid.world_to_cell(np.asarray(emerged_W, dtype=float).reshape(-1, 2))
        else:
            emerged = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        centres = np.array([t.position_W for t in obs.tracks], dtype=float).reshape(-1, 2)
        time_s, sources = fast.travel_time_layers(
            obs.static_occupied, obs.visible, (r0, r1, c0, c1), pad, (g.origin_x_m, g.origin_y_m, g.resolution_m),
            centres, np.array([t.radius_m for t in obs.tracks], dtype=float), block, threshold * threshold, emerged,
            (step, math.sqrt(2.0) * step), limits.cap_m, limits.offset_m, limits.contact_m, limits.speed_bound_mps,
        )
        return TravelTimeField(grid=grid, time_s=time_s, sources=sources, cap_s=limits.longest_contingency_s)
    occupied = np.asarray(obs.static_occupied, dtype=bool)
    visible = np.asarray(obs.visible, dtype=bool)
    occ_pad = _crop(occupied, r0 - pad, r1 + pad, c0 - pad, c1 + pad, outside=False)
    blocked = occ_pad | _crop(visible, r0 - pad, r1 + pad, c0 - pad, c1 + pad, outside=False)
    pad_grid = GridSpec(g.origin_x_m + (c0 - pad) * g.resolution_m, g.origin_y_m + (r0 - pad) * g.resolution_m,
                        g.resolution_m, r1 - r0 + 2 * pad, c1 - c0 + 2 * pad)
    blocked |= _body_cells(obs.tracks, pad_grid)
    free_fine = np.ascontiguousarray(~occ_pad[pad:-pad, pad:-pad])
    # Anyone may stand beyond the map where its edge is not seen: those free edge cells are
    # sources (a lower bound of any path from outside, which has to cross them). Beyond a seen
    # edge a body would be seen too (the sensors' rays do not stop at the map's edge).
    rr = np.arange(r0, r1)[:, None]
    cc = np.arange(c0, c1)[None, :]
    border = (rr <= 0) | (rr >= g.rows - 1) | (cc <= 0) | (cc >= g.cols - 1)
    border &= ~_crop(visible, r0, r1, c0, c1, outside=False)
    sources, passable = coarse_layers(blocked, free_fine, border, pad, block, threshold * threshold)
    rows, cols = sources.shape
    if emerged_W is not None and len(emerged_W):
        er, ec = grid.world_to_cell(np.asarray(emerged_W, dtype=float).reshape(-1, 2))
        inside = (er >= 0) & (er < rows) & (ec >= 0) & (ec < cols)
        sources[er[inside], ec[inside]] = True
        passable[er[inside], ec[inside]] = True
    dist = geodesic_distance(passable, sources, step, math.sqrt(2.0) * step, limits.cap_m)
    time_s = np.maximum(0.0, dist - limits.offset_m - limits.contact_m) / limits.speed_bound_mps
    return TravelTimeField(grid=grid, time_s=time_s, sources=sources & passable, cap_s=limits.longest_contingency_s)


@dataclass(frozen=True)
class ContingencyPaths:
    """Contingencies of M first steps, each braking after each of P delays.

    Attributes:
        states: ``(M, P, K, 5)`` rows ``(x, y, theta, v, omega)`` every ``t_s`` step; after
            the robot is at rest the rows repeat the rest state.
        t_s: ``(K,)`` [s] time of each row from the start of the tick.
        stop: ``(M, P)`` index of the first row at rest after the last moving one (0 when the
            robot never moves).
        delays_s: ``(P,)`` [s] brake delays after the first tick: 0 and the latency.
    """

    states: np.ndarray
    t_s: np.ndarray
    stop: np.ndarray
    delays_s: np.ndarray


def _arc(start: np.ndarray, steps: int, dt_s: float) -> np.ndarray:
    """``(M, steps + 1, 5)``: constant ``(v, omega)`` of each start row for ``steps`` steps (exact arcs)."""
    j = np.arange(steps + 1, dtype=float)[None, :] * dt_s
    x, y, th, v, w = (start[:, i, None] for i in range(5))
    th_t = th + w * j
    small = np.abs(w) < 1e-9
    safe_w = np.where(small, 1.0, w)
    x_t = np.where(small, x + v * np.cos(th) * j, x + v / safe_w * (np.sin(th_t) - np.sin(th)))
    y_t = np.where(small, y + v * np.sin(th) * j, y - v / safe_w * (np.cos(th_t) - np.cos(th)))
    out = np.empty((start.shape[0], steps + 1, 5))
    out[..., X], out[..., Y], out[..., THETA] = x_t, y_t, th_t
    out[..., V] = np.broadcast_to(v, x_t.shape)
    out[..., OMEGA] = np.broadcast_to(w, x_t.shape)
    return out


def _brake(start: np.ndarray, limits: Limits, steps: int, dt_s: float) -> np.ndarray:
    """``(M, steps + 1, 5)``: v to 0 at the braking limit, omega to 0 at its acceleration limit
    (candidate 0's ramps, ``planner.primitives.braking_rollouts``), midpoint rule."""
    n = start.shape[0]
    j = np.arange(1, steps + 1, dtype=float)[None, :]
    v = np.empty((n, steps + 1))
    w = np.empty((n, steps + 1))
    v[:, 0], w[:, 0] = start[:, V], start[:, OMEGA]
    v[:, 1:] = np.maximum(0.0, start[:, V, None] - limits.a_brake_mps2 * dt_s * j)
    dw = limits.omega_acc_max_radps2 * dt_s * j
    w0 = start[:, OMEGA, None]
    w[:, 1:] = np.where(w0 >= 0.0, np.maximum(0.0, w0 - dw), np.minimum(0.0, w0 + dw))
    th = np.empty((n, steps + 1))
    th[:, 0] = start[:, THETA]
    th[:, 1:] = start[:, THETA, None] + np.cumsum(0.5 * (w[:, :-1] + w[:, 1:]) * dt_s, axis=1)
    th_mid = 0.5 * (th[:, :-1] + th[:, 1:])
    ds = 0.5 * (v[:, :-1] + v[:, 1:]) * dt_s
    out = np.empty((n, steps + 1, 5))
    out[:, 0] = start
    out[:, 1:, X] = start[:, X, None] + np.cumsum(ds * np.cos(th_mid), axis=1)
    out[:, 1:, Y] = start[:, Y, None] + np.cumsum(ds * np.sin(th_mid), axis=1)
    out[:, :, THETA], out[:, :, V], out[:, :, OMEGA] = th, v, w
    return out


def contingency_paths(starts: np.ndarray, firsts: np.ndarray, limits: FailsafeLimits) -> ContingencyPaths:
    """The contingency of each first step: that step over the tick, then braking to rest.

    The first tick is the straight chord from ``starts`` to ``firsts`` with the speed
    interpolated (the rollout's own step); then the command of the first step is held for a
    delay (0 and ``latency_s``: the drive brakes somewhere in between) and the robot brakes
    at ``motion.a_brake_mps2``, its turn rate ramping to 0 at ``motion.omega_acc_max_radps2``.

    Args:
        starts: ``(M, 5)`` states at the start of the tick.
        firsts: ``(M, 5)`` states one tick later (a candidate's step 1).
        limits: the test's numbers.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, 5)
    firsts = np.asarray(firsts, dtype=float).reshape(-1, 5)
    tau, delays, hold_steps, k = _schedule(limits, float(np.max(np.abs(firsts[:, V]), initial=0.0)))
    states, stop = _contingency(starts, firsts, hold_steps, k, tau, limits.motion)
    return ContingencyPaths(states=states, t_s=tau * np.arange(k), stop=stop, delays_s=delays)


def _schedule(limits: FailsafeLimits, v_top_mps: float) -> tuple[float, np.ndarray, np.ndarray, int]:
    """The contingencies' rows: ``(tau, delays, hold_steps, k)``, the row spacing [s], the brake
    delays [s], the rows each delay holds the command and the rows of a path braking from
    ``v_top_mps`` (the arrays are shared: read only)."""
    tau, delays, hold_steps, most = _delays(limits)
    v_top = max(v_top_mps, 1e-9)
    brake_steps = int(math.ceil(v_top / (limits.motion.a_brake_mps2 * tau) + 1e-9)) + 1
    return tau, delays, hold_steps, SUBSTEPS + most + brake_steps + 1


@functools.lru_cache(maxsize=64)
def _delays(limits: FailsafeLimits) -> tuple[float, np.ndarray, np.ndarray, int]:
    """``(tau, delays, hold_steps, max(hold_steps))`` of ``_schedule``, once per limits."""
    tau = limits.tick_s / SUBSTEPS
    delays = np.array([0.0] if limits.latency_s <= 0.0 else [0.0, limits.latency_s])
    hold_steps = np.array([int(math.ceil(d / tau - 1e-9)) for d in delays], dtype=np.int64)
    delays.flags.writeable = False
    hold_steps.flags.writeable = False
    return tau, delays, hold_steps, int(hold_steps.max())


@functools.lru_cache(maxsize=256)
def _row_times(tau_s: float, k: int) -> np.ndarray:
    """``tau_s * arange(k)`` [s], read only, once per schedule."""
    t_s = tau_s * np.arange(k)
    t_s.flags.writeable = False
    return t_s


@functools.lru_cache(maxsize=64)
def _speed_levels(limits: FailsafeLimits, levels: int) -> tuple[np.ndarray, int, np.ndarray]:
    """``speed_bound_mps``'s speeds, and the rows and their times of their contingencies, once per limits."""
    v = np.linspace(0.0, limits.motion.v_max_mps, levels)
    v.flags.writeable = False
    tau, _, _, k = _schedule(limits, float(np.max(np.abs(v))))
    return v, k, _row_times(tau, k)


def _contingency(
    starts: np.ndarray, firsts: np.ndarray, hold_steps: np.ndarray, k: int, tau: float, motion: Limits
) -> tuple[np.ndarray, np.ndarray]:
    """``(states, stop)`` of ``contingency_paths``: ``_contingency_numpy``'s, compiled on the fast path."""
    if kernels.compiled():
        return fast.contingency(
            starts, firsts, hold_steps, k, SUBSTEPS, tau, motion.a_brake_mps2 * tau, motion.omega_acc_max_radps2 * tau
        )
    return _contingency_numpy(starts, firsts, hold_steps, k, tau, motion)


def _contingency_numpy(
    starts: np.ndarray, firsts: np.ndarray, hold_steps: np.ndarray, k: int, tau: float, motion: Limits
) -> tuple[np.ndarray, np.ndarray]:
    """``(states, stop)`` of ``contingency_paths``, the numpy reference."""
    m = starts.shape[0]
    frac = np.arange(SUBSTEPS + 1, dtype=float)[None, :, None] / SUBSTEPS
    tick = starts[:, None, :] + frac * (firsts - starts)[:, None, :]
    out = np.empty((m, len(hold_steps), k, 5))
    for p, hold in enumerate(hold_steps.tolist()):
        held = _arc(firsts, hold, tau)
        braking = _brake(held[:, -1], motion, k - SUBSTEPS - hold - 1, tau)
        out[:, p] = np.concatenate([tick[:, :-1], held[:, :-1], braking], axis=1)
    moving = np.abs(out[..., V]) > 0.0
    last = k - 1 - np.argmax(moving[..., ::-1], axis=-1)
    stop = np.where(moving.any(axis=-1), np.minimum(last + 1, k - 1), 0)
    return out, stop


@dataclass(frozen=True)
class MapClearance:
    """The static map for the wall check: its occupied cells, and the distance from every cell
    centre to the nearest occupied one (only used to skip rows far from any wall).

    Attributes:
        grid: geometry of the layers.
        clearance_m: ``(rows, cols)`` [m] distance between cell centres to the nearest occupied
            cell (inf without any; 0 on an occupied cell).
        occupied: ``(rows, cols)`` bool, the cells whose squares are obstacles (off the map: free).
        edge: ``(rows, cols)`` bool, the occupied cells with a free side neighbour (or one off
            the map): the union of the occupied squares is nearest a point outside it at one of
            these, so the compiled wall check scans only them (and the cell a row starts in).
        edge_start, edge_cols: ``edge`` row by row: the columns of row i's edge cells are
            ``edge_cols[edge_start[i]:edge_start[i + 1]]``, ascending.
    """

    grid: GridSpec
    clearance_m: np.ndarray
    occupied: np.ndarray
    edge: np.ndarray
    edge_start: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    edge_cols: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rows, cols = np.nonzero(self.edge)
        object.__setattr__(self, "edge_cols", np.ascontiguousarray(cols, dtype=np.int64))
        start = np.searchsorted(rows, np.arange(self.edge.shape[0] + 1)).astype(np.int64)
        object.__setattr__(self, "edge_start", start)

    @staticmethod
    def of(obs: Observation) -> MapClearance:
        """The clearance of ``obs.static_occupied`` (scipy's exact transform)."""
        occupied = np.ascontiguousarray(obs.static_occupied, dtype=bool)
        if not occupied.any():
            return MapClearance(obs.grid, np.full(occupied.shape, np.inf), occupied, occupied.copy())
        clearance = np.asarray(ndimage.distance_transform_edt(~occupied, sampling=obs.grid.resolution_m), dtype=float)
        return MapClearance(obs.grid, clearance, occupied, _edge_cells(occupied))

    @staticmethod
    def none() -> MapClearance:
        """No walls anywhere."""
        empty = np.zeros((1, 1), dtype=bool)
        return MapClearance(GridSpec(0.0, 0.0, 1.0, 1, 1), np.full((1, 1), np.inf), empty, empty)

    def at(self, xy_W: np.ndarray) -> np.ndarray:
        """Clearance at points ``(..., 2)`` [m] (inf off the map)."""
        row, col = self.grid.world_to_cell(xy_W)
        inside = (row >= 0) & (row < self.grid.rows) & (col >= 0) & (col < self.grid.cols)
        out = np.full(row.shape, np.inf)
        out[inside] = self.clearance_m[row[inside], col[inside]]
        return out

    def distance_m(self, xy_W: np.ndarray, reach_m: float) -> np.ndarray:
        """Exact distance from points ``(N, 2)`` to the nearest occupied square [m]; inf where
        none is within ``reach_m`` (off the map is free)."""
        xy = np.asarray(xy_W, dtype=float).reshape(-1, 2)
        g = self.grid
        out = np.full(len(xy), np.inf)
        for i, (x, y) in enumerate(xy):
            c0, c1 = (int(np.floor((v - g.origin_x_m) / g.resolution_m)) for v in (x - reach_m, x + reach_m))
            r0, r1 = (int(np.floor((v - g.origin_y_m) / g.resolution_m)) for v in (y - reach_m, y + reach_m))
            c0, r0 = max(c0, 0), max(r0, 0)
            rows, cols = np.nonzero(self.occupied[r0 : r1 + 1, c0 : c1 + 1])
            if rows.size:
                d = float(_box_distance(x, y, g.origin_x_m + (cols + c0) * g.resolution_m,
                                        g.origin_y_m + (rows + r0) * g.resolution_m, g.resolution_m).min())
                out[i] = d if d <= reach_m else np.inf
        return out


def wall_radius_m(clearance: MapClearance, starts_W: np.ndarray, robot_radius_m: float) -> np.ndarray:
    """``(N,)`` the disc radius of the wall check for paths that start at ``starts_W`` ``(N, 2)`` [m].

    The robot's radius plus ``WALL_MARGIN_M``; for a start already nearer an occupied square than
    that but clear of it (the drive drifted off its modelled contingency), the start's own
    clearance less ``WALL_HOLD_SLACK_M`` (never under the radius): from there standing still and
    moving away pass, moving nearer does not. Without this every path, standing still included,
    fails at its first row and the robot holds beside the wall for good.
    """
    full = robot_radius_m + WALL_MARGIN_M
    xy = np.asarray(starts_W, dtype=float).reshape(-1, 2)
    # the cell centres' clearance less a cell diagonal bounds the exact distance from below:
    # the usual tick, far from every wall, needs no scan
    if (clearance.at(xy) - math.sqrt(2.0) * clearance.grid.resolution_m > full).all():
        return np.full(len(xy), full)
    points, index = np.unique(xy, axis=0, return_inverse=True)
    d0 = clearance.distance_m(points, full + 2.0 * clearance.grid.resolution_m)[index.reshape(-1)]
    inside = (d0 <= full) & (d0 > robot_radius_m)
    return np.where(inside, np.maximum(d0 - WALL_HOLD_SLACK_M, robot_radius_m), full)


def _edge_cells(occupied: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` bool: occupied cells with a side neighbour that is free or off the map."""
    inner = np.zeros(occupied.shape, dtype=bool)
    inner[1:-1, 1:-1] = occupied[:-2, 1:-1] & occupied[2:, 1:-1] & occupied[1:-1, :-2] & occupied[1:-1, 2:]
    return np.ascontiguousarray(occupied & ~inner)


def _box_distance(x: np.ndarray | float, y: np.ndarray | float, x0: np.ndarray, y0: np.ndarray, size: float) -> np.ndarray:
    """Distance from points ``(x, y)`` to the squares ``[x0, x0 + size] x [y0, y0 + size]`` [m]."""
    dx = np.maximum(np.maximum(x0 - x, 0.0), x - (x0 + size))
    dy = np.maximum(np.maximum(y0 - y, 0.0), y - (y0 + size))
    result: np.ndarray = np.sqrt(dx * dx + dy * dy)
    return result


def _segment_distance(px: np.ndarray, py: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``(px, py)`` ``(N, W)`` to the segments ``a -> b`` ``(N, 2)`` [m]."""
    ux, uy = (b[:, 0] - a[:, 0])[:, None], (b[:, 1] - a[:, 1])[:, None]
    ax, ay = a[:, 0, None], a[:, 1, None]
    length2 = ux * ux + uy * uy
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length2 > 0.0, np.minimum(1.0, np.maximum(0.0, ((px - ax) * ux + (py - ay) * uy) / length2)), 0.0)
    dx, dy = ax + t * ux - px, ay + t * uy - py
    result: np.ndarray = np.sqrt(dx * dx + dy * dy)
    return result


def wall_hits_reference(clearance: MapClearance, from_W: np.ndarray, to_W: np.ndarray, need_m: np.ndarray) -> np.ndarray:
    """Whether each segment ``from -> to`` ``(N, 2)``, swept by a disc of radius ``need_m``
    ``(N,)``, meets an occupied cell's square (distance ``<= need``); the numpy reference.

    Exact: the distance between a segment and a square apart from it is attained at a vertex of
    one of them (both are convex), so it is the least of the ends' distances to the square and
    the square's corners' distances to the segment. A segment at least as long as its start's
    distance to a square counts as meeting it (conservative; rows are a few centimetres apart
    and every need at least the robot's radius, so it does not arise). Rows whose cell's centre
    clearance, less a cell diagonal and the segment, exceeds ``need`` are skipped: every square
    is at least that far.
    """
    a = np.asarray(from_W, dtype=float).reshape(-1, 2)
    b = np.asarray(to_W, dtype=float).reshape(-1, 2)
    need = np.asarray(need_m, dtype=float).reshape(-1)
    out = np.zeros(len(a), dtype=bool)
    g = clearance.grid
    res = g.resolution_m
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    step = np.sqrt(dx * dx + dy * dy)
    row, col = g.world_to_cell(a)
    inside = (row >= 0) & (row < g.rows) & (col >= 0) & (col < g.cols)
    clear = np.full(len(a), np.inf)
    clear[inside] = clearance.clearance_m[row[inside], col[inside]]
    near = np.flatnonzero(~inside | ~(clear - math.sqrt(2.0) * res - step > need))
    if near.size == 0 or not clearance.occupied.any():
        return out
    half = int(math.ceil(float(np.max(need[near] + step[near])) / res)) + 1
    offsets = np.arange(-half, half + 1)
    for lo in range(0, near.size, 256):  # a window of cells round each row, 256 rows at a time
        idx = near[lo : lo + 256]
        rr = row[idx, None, None] + offsets[None, :, None]
        cc = col[idx, None, None] + offsets[None, None, :]
        rr, cc = np.broadcast_arrays(rr, cc)
        rr, cc = rr.reshape(len(idx), -1), cc.reshape(len(idx), -1)
        on_map = (rr >= 0) & (rr < g.rows) & (cc >= 0) & (cc < g.cols)
        occ = np.zeros(rr.shape, dtype=bool)
        occ[on_map] = clearance.occupied[rr[on_map], cc[on_map]]
        x0 = g.origin_x_m + cc * res
        y0 = g.origin_y_m + rr * res
        ai, bi, ni, si = a[idx], b[idx], need[idx, None], step[idx, None]
        d0 = _box_distance(ai[:, 0, None], ai[:, 1, None], x0, y0, res)
        d = np.minimum(d0, _box_distance(bi[:, 0, None], bi[:, 1, None], x0, y0, res))
        for cx, cy in ((x0, y0), (x0 + res, y0), (x0, y0 + res), (x0 + res, y0 + res)):
            d = np.minimum(d, _segment_distance(cx, cy, ai, bi))
        out[idx] = (occ & ((d0 <= ni) | (si >= d0) | (d <= ni))).any(axis=1)
    return out


def wall_hits(clearance: MapClearance, from_W: np.ndarray, to_W: np.ndarray, need_m: np.ndarray) -> np.ndarray:
    """``wall_hits_reference``'s answer, compiled on the fast path."""
    if kernels.compiled():
        g = clearance.grid
        return fast.wall_hits(from_W, to_W, need_m, clearance.clearance_m, (clearance.edge_start, clearance.edge_cols),
                              (g.origin_x_m, g.origin_y_m, g.resolution_m))
    return wall_hits_reference(clearance, from_W, to_W, need_m)


@dataclass(frozen=True)
class Verdict:
    """The test's answer for M contingencies.

    Attributes:
        admissible: ``(M,)`` bool, every delay's contingency passes.
        first_violation: ``(M, P)`` row index of the first failing row (-1: none).
        margin_s: ``(M,)`` [s] the least ``T(p(t)) - t`` along the contingencies (inf: no
            person can come within the longest contingency).
    """

    admissible: np.ndarray
    first_violation: np.ndarray
    margin_s: np.ndarray


def row_segments(
    paths: ContingencyPaths, robot_radius_m: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's swept segment for the wall check: ``(from, to, need)``, ``(M * P, K, 2)``,
    ``(M * P, K, 2)`` and ``(M * P, K)`` (``robot_radius_m``: one radius, or one per path).

    A row before the rest row sweeps the segment to the next row; the robot's path between them
    is an arc turning by ``dtheta`` (the rows' headings; under pi), at most
    ``s / 2 * tan(dtheta / 4)`` off that chord, so the disc it sweeps keeps inside the chord's
    swept by the radius plus that. The rest row (and rows past it) is a point with the radius.
    """
    xy = paths.states[..., :2].reshape(-1, paths.t_s.size, 2)
    theta = paths.states[..., THETA].reshape(-1, paths.t_s.size)
    stop = paths.stop.reshape(-1)
    before = np.arange(paths.t_s.size)[None, :] < stop[:, None]
    to = xy.copy()
    to[:, :-1] = np.where(before[:, :-1, None], xy[:, 1:], xy[:, :-1])
    d = to - xy
    step = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    turn = np.zeros(theta.shape)
    turn[:, :-1] = np.minimum(np.abs(theta[:, 1:] - theta[:, :-1]), math.pi)
    radius = np.broadcast_to(np.asarray(robot_radius_m, dtype=float).reshape(-1, 1), step.shape)
    need = np.where(before, radius + 0.5 * step * np.tan(0.25 * turn), radius)
    return xy, to, need


def _first_violation(
    field: TravelTimeField, paths: ContingencyPaths, clearance: MapClearance, radius_m: np.ndarray, speed_mps: float
) -> tuple[np.ndarray, np.ndarray]:
    """``_first_violation_numpy``'s ``(first, margin)``, compiled on the fast path (``radius_m``:
    ``(M * P,)`` each path's disc radius in the wall check)."""
    if kernels.compiled():
        m, p = paths.stop.shape
        g, c = field.grid, clearance.grid
        return fast.first_violation(
            paths.states.reshape(m * p, -1, 5), paths.t_s, paths.stop.reshape(-1),
            field.time_s, (g.origin_x_m, g.origin_y_m, g.resolution_m),
            clearance.clearance_m, (clearance.edge_start, clearance.edge_cols), (c.origin_x_m, c.origin_y_m, c.resolution_m),
            radius_m, 1.0 / speed_mps,
        )
    return _first_violation_numpy(field, paths, clearance, radius_m, speed_mps)


def _first_violation_numpy(
    field: TravelTimeField, paths: ContingencyPaths, clearance: MapClearance, radius_m: np.ndarray, speed_mps: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(first, margin)`` of every ``(M * P)`` path: the first row ``j <= stop`` where
    ``T(p_j) - |p_{j+1} - p_j| / speed <= t_{j+1}`` (at ``stop``: ``T(p_j) <= t_j``) or the
    row's swept disc meets an occupied square (``row_segments``, ``wall_hits``; -1: none), and
    the least ``T(p_j) - need_j`` over those rows."""
    xy, to, wall_need = row_segments(paths, radius_m)
    stop = paths.stop.reshape(-1)
    k = paths.t_s.size
    j = np.arange(k)[None, :]
    t_here = field.at(xy)
    d = to - xy
    seg = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    t_next = np.append(paths.t_s[1:], paths.t_s[-1])
    need = np.where(j < stop[:, None], t_next[None, :] + seg / speed_mps, paths.t_s[None, :])
    active = j <= stop[:, None]
    # A robot that never moves is at rest throughout: contact with it is allowed.
    gap = np.where(active & (stop[:, None] > 0), t_here - need, np.inf)
    wall = np.zeros(active.shape, dtype=bool)
    wall[active] = wall_hits_reference(clearance, xy[active], to[active], wall_need[active])
    bad = active & ((gap <= 0.0) | wall)
    first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), -1)
    return first, gap.min(axis=1)


def check_paths(
    field: TravelTimeField, paths: ContingencyPaths, clearance: MapClearance, limits: FailsafeLimits
) -> Verdict:
    """Which contingencies keep ahead of every hidden person and clear of the map.

    Between rows the robot moves at most ``|p_{j+1} - p_j|`` and T, a travel time at a bounded
    speed, drops at most that over ``speed_bound_mps``: row j passes when
    ``T(p_j) - |p_{j+1} - p_j| / speed > t_{j+1}``, the rest row when ``T > t``. A contingency
    that never moves (at rest from the start: standing, or turning on the spot) is at rest
    throughout and passes whatever T (only the wall check applies).

    The wall check is exact against the map's occupied squares: a row passes when the segment
    to the next row, swept by the robot's radius and ``WALL_MARGIN_M`` plus the arc's bulge off
    that chord (``row_segments``), keeps strictly clear of every occupied cell's square
    (``wall_hits``); the rest row when its disc does. A path from a start already inside that
    margin keeps to the start's own clearance instead (``wall_radius_m``). docs/PLANNER.md states
    what it assumes of the walls.
    """
    m, p = paths.stop.shape
    radius = wall_radius_m(clearance, paths.states[:, :, 0, :2], limits.robot_radius_m)
    first, margin = _first_violation(field, paths, clearance, radius, limits.speed_bound_mps)
    first = first.reshape(m, p)
    return Verdict(admissible=np.asarray((first < 0).all(axis=1)), first_violation=first, margin_s=margin.reshape(m, p).min(axis=1))


def first_step(robot: RobotState, command: Command, limits: Limits, tick_s: float) -> np.ndarray:
    """``(5,)`` the state one tick after ``robot`` starts tracking ``command`` at the limits
    (the planner's rollout of a one-primitive candidate)."""
    library = PrimitiveLibrary(np.array([[command.v_mps]]), np.array([[command.omega_radps]]), 1, tick_s)
    return rollout(library, robot, limits, 1)[0, 1]


@dataclass(frozen=True)
class MotionVerdict:
    """``check_motion``'s answer.

    Attributes:
        admissible: the commanded motion passes the test.
        margin_s: the least ``T(p(t)) - t`` along its contingency [s].
        contingency: the contingency checked, braking right after the tick (rows, times).
        field: the travel-time field used.
    """

    admissible: bool
    margin_s: float
    contingency: Contingency
    field: TravelTimeField


@dataclass(frozen=True)
class Contingency:
    """A stored contingency: what the robot does if no later motion passes the test.

    Attributes:
        start_time_s: observation time at which it was checked [s].
        t_s: ``(K,)`` [s] time of each row from ``start_time_s``.
        states: ``(K, 5)`` rows ``(x, y, theta, v, omega)``: the tick of the chosen candidate,
            then braking to rest at once (the delay-0 path; the latency one passed too).
    """

    start_time_s: float
    t_s: np.ndarray
    states: np.ndarray

    def command_at(self, time_s: float, tick_s: float) -> Command:
        """The twist to hold from ``time_s``: the contingency's speed and turn rate one tick later
        (interpolated; at rest past its end)."""
        t = time_s - self.start_time_s + tick_s
        if t >= float(self.t_s[-1]):
            return Command(0.0, 0.0)
        v = float(np.interp(t, self.t_s, self.states[:, V]))
        if v <= 1e-9:  # at rest (interpolation leaves rounding dust)
            return Command(0.0, 0.0)
        return Command(v, float(np.interp(t, self.t_s, self.states[:, OMEGA])))

    def remaining_W(self, time_s: float) -> np.ndarray:
        """``(K', 2)`` [m] the path still ahead at ``time_s`` (for display)."""
        keep = self.t_s >= time_s - self.start_time_s - 1e-9
        return np.asarray(self.states[keep, :2])


def _contingency_of(paths: ContingencyPaths, index: int, time_s: float) -> Contingency:
    stop = int(paths.stop[index, 0])
    return Contingency(time_s, paths.t_s[: stop + 1].copy(), paths.states[index, 0, : stop + 1].copy())


def check_motion(
    obs: Observation,
    command: Command,
    limits: FailsafeLimits,
    emerged_W: np.ndarray | None = None,
    field: TravelTimeField | None = None,
    clearance: MapClearance | None = None,
) -> MotionVerdict:
    """The whole test for one commanded motion from the observation's robot state.

    Args:
        obs: the tick's observation (map, visibility, tracks, robot state and radius).
        command: the twist the robot would hold for the tick.
        limits: the test's numbers (``limits.robot_radius_m`` should be ``obs.robot_radius_m``).
        emerged_W: humans just seen (``EmergenceMemory.update``), sources too.
        field: the field of this observation when already built (else built here).
        clearance: the map's clearance when already computed (else computed here).
    """
    field = field if field is not None else travel_time_field(obs, limits, emerged_W)
    clearance = clearance if clearance is not None else MapClearance.of(obs)
    robot = obs.robot
    start = np.array([robot.x_m, robot.y_m, robot.theta_rad, robot.v_mps, robot.omega_radps])
    first = first_step(robot, command, limits.motion, limits.tick_s)
    paths = contingency_paths(start[None, :], first[None, :], limits)
    verdict = check_paths(field, paths, clearance, limits)
    return MotionVerdict(
        admissible=bool(verdict.admissible[0]),
        margin_s=float(verdict.margin_s[0]),
        contingency=_contingency_of(paths, 0, obs.time_s),
        field=field,
    )


def speed_bound_mps(field: TravelTimeField, robot: RobotState, limits: FailsafeLimits, levels: int = 16) -> float:
    """``failsafe_v_bound_mps``: the highest speed v of ``levels`` in ``[0, v_max]`` such that the
    robot, at its pose and turn rate moving at v for a tick, then braking (after 0 and after the
    latency), keeps ahead of every hidden person (walls not considered); 0 when none does.
    Compiled on the fast path (``speed_bound_mps_reference``: the numpy reference)."""
    if not kernels.compiled():
        return speed_bound_mps_reference(field, robot, limits, levels)
    v, k, t_s = _speed_levels(limits, levels)
    tau, _, hold_steps, _ = _delays(limits)
    g = field.grid
    motion = limits.motion
    return fast.speed_bound(
        (robot.x_m, robot.y_m, robot.theta_rad, robot.omega_radps), v, limits.tick_s, hold_steps, k, SUBSTEPS, tau,
        motion.a_brake_mps2 * tau, motion.omega_acc_max_radps2 * tau, t_s, field.time_s,
        (g.origin_x_m, g.origin_y_m, g.resolution_m), 1.0 / limits.speed_bound_mps,
    )


def speed_bound_mps_reference(field: TravelTimeField, robot: RobotState, limits: FailsafeLimits, levels: int = 16) -> float:
    """``speed_bound_mps`` by the numpy paths: ``contingency_paths`` and ``check_paths`` without walls."""
    v = np.linspace(0.0, limits.motion.v_max_mps, levels)
    start = np.tile([robot.x_m, robot.y_m, robot.theta_rad, 0.0, robot.omega_radps], (levels, 1))
    start[:, V] = v
    first = _arc(start, 1, limits.tick_s)[:, 1]
    paths = contingency_paths(start, first, limits)
    ok = check_paths(field, paths, MapClearance.none(), limits).admissible
    return float(v[ok].max()) if ok.any() else 0.0


def _assess_compiled(
    field: TravelTimeField, starts: np.ndarray, firsts: np.ndarray, clearance: MapClearance, limits: FailsafeLimits,
    robot: RobotState,
) -> tuple[ContingencyPaths, Verdict, float]:
    """``contingency_paths``, ``check_paths`` and ``speed_bound_mps`` of one tick in one compiled call
    (the same rows, verdicts and bound: ``Failsafe.assess`` runs those three on the numpy path)."""
    motion = limits.motion
    tau, delays, hold_steps, k = _schedule(limits, float(np.max(np.abs(firsts[:, V]), initial=0.0)))
    t_s = _row_times(tau, k)
    levels_v, k_levels, t_levels = _speed_levels(limits, 16)
    g, c = field.grid, clearance.grid
    states, stop, admissible, first, margin, v_bound = fast.assess(
        starts, firsts, (hold_steps, k, SUBSTEPS, tau, motion.a_brake_mps2 * tau, motion.omega_acc_max_radps2 * tau, t_s),
        (field.time_s, (g.origin_x_m, g.origin_y_m, g.resolution_m)),
        (clearance.clearance_m, (clearance.edge_start, clearance.edge_cols), (c.origin_x_m, c.origin_y_m, c.resolution_m)),
        wall_radius_m(clearance, starts[:, :2], limits.robot_radius_m), 1.0 / limits.speed_bound_mps,
        (robot.x_m, robot.y_m, robot.theta_rad, robot.omega_radps), (levels_v, limits.tick_s, k_levels, t_levels),
    )
    paths = ContingencyPaths(states=states, t_s=t_s, stop=stop, delays_s=delays)
    return paths, Verdict(admissible=admissible, first_violation=first, margin_s=margin), v_bound


@dataclass(frozen=True)
class FailsafeTick:
    """The test of one planning tick (the planner keeps it in its ``TickContext``).

    Attributes:
        limits: the numbers used.
        field: the travel-time field.
        paths: the contingencies of the candidates' first steps, one per prefix group.
        verdict: the test's answer per group.
        admissible: ``(N,)`` bool per candidate (its group's answer).
        group: ``(N,)`` the prefix group of each candidate (row of ``paths``).
        v_bound_mps: ``speed_bound_mps`` of the tick [m/s].
        timed_out: the test ran past its budget (nothing counts as admissible).
        field_ms, check_ms: CPU time of the field and of the rest [ms].
    """

    limits: FailsafeLimits
    field: TravelTimeField
    paths: ContingencyPaths
    verdict: Verdict
    admissible: np.ndarray
    group: np.ndarray
    v_bound_mps: float
    timed_out: bool = False
    field_ms: float = 0.0
    check_ms: float = 0.0

    def contingency(self, candidate: int, time_s: float) -> Contingency:
        """The contingency of ``candidate`` (braking right after the tick), from ``time_s``."""
        return _contingency_of(self.paths, int(self.group[candidate]), time_s)


class Failsafe:
    """The planner's fail-safe state: emergence memory, the map's clearance, the last field and
    the stored contingency.

    Attributes:
        stored: the last admissible contingency (None: none since ``reset``).
    """

    def __init__(self) -> None:
        self.memory = EmergenceMemory()
        self.stored: Contingency | None = None
        self._clearance_key: tuple[object, ...] | None = None
        self._clearance: MapClearance | None = None
        self._field_key: tuple[object, ...] | None = None
        self._field: TravelTimeField | None = None

    def reset(self) -> None:
        """Forget the episode: emergence memory, stored contingency and cached field."""
        self.memory.reset()
        self.stored = None
        self._field_key = None
        self._field = None

    def clearance(self, obs: Observation) -> MapClearance:
        """The map's clearance, computed once per map."""
        occupied = np.asarray(obs.static_occupied, dtype=bool)
        key: tuple[object, ...] = (obs.grid, occupied.shape, hash(np.packbits(occupied).tobytes()))
        if self._clearance is None or self._clearance_key != key:
            self._clearance = MapClearance.of(obs)
            self._clearance_key = key
        return self._clearance

    def field(self, obs: Observation, params: PlannerParams, limits: FailsafeLimits) -> TravelTimeField:
        """The field of ``obs`` (kept for the same observation object and limits: a guard
        refusal plans the same tick again)."""
        key = (id(obs), obs.time_s, limits, params.failsafe_emerged_hold_s)
        if self._field is None or self._field_key != key:
            emerged = self.memory.update(obs.time_s, obs.tracks, params.failsafe_emerged_hold_s)
            self._field = travel_time_field(obs, limits, emerged)
            self._field_key = key
        return self._field

    def assess(
        self, obs: Observation, params: PlannerParams, limits: FailsafeLimits, field: TravelTimeField, states: np.ndarray,
        group: np.ndarray, representative: np.ndarray, field_ms: float = 0.0,
    ) -> FailsafeTick:
        """Test every candidate's contingency (one per prefix group: candidates of a group share
        their first step).

        Args:
            obs: the tick's observation.
            params: the tick's parameters.
            limits: ``FailsafeLimits.from_params`` of the tick.
            field: ``self.field`` of the tick, with these limits.
            states: ``(N, T+1, 5)`` the candidates' rollouts.
            group: ``(N,)`` the prefix group of each candidate.
            representative: ``(G,)`` one candidate of each group.
            field_ms: CPU time the field took [ms] (counted against ``failsafe_budget_ms``).
        """
        t0 = time.thread_time_ns()
        reps = states[representative]
        if kernels.compiled():
            paths, verdict, v_bound = _assess_compiled(field, reps[:, 0], reps[:, 1], self.clearance(obs), limits, obs.robot)
        else:
            paths = contingency_paths(reps[:, 0], reps[:, 1], limits)
            verdict = check_paths(field, paths, self.clearance(obs), limits)
            v_bound = speed_bound_mps(field, obs.robot, limits)
        check_ms = (time.thread_time_ns() - t0) / 1e6
        timed_out = params.failsafe_budget_ms > 0.0 and field_ms + check_ms > params.failsafe_budget_ms
        admissible = verdict.admissible[group] & (not timed_out)
        return FailsafeTick(limits, field, paths, verdict, admissible, group, v_bound, timed_out, field_ms, check_ms)

    def store(self, tick: FailsafeTick, candidate: int, time_s: float) -> Contingency:
        """Keep ``candidate``'s contingency as the one to run if no later candidate passes."""
        self.stored = tick.contingency(candidate, time_s)
        return self.stored
