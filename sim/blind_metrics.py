"""Metrics of leaping blind: late detections, contacts with hidden humans, blind overspeed.

Sharma & How ("Look Before You Leap") argue that a fast robot must look
before it leaps: the danger is "any unseen human who might be occupying the
unobserved space needed to pass". These measures say how often and how badly
a robot drove into space it had not seen. They combine the simulator's ground
truth with what the robot's sensors saw (``sim.sensors.SensorReading``):

- ``late_detections``: humans first seen, or seen again after at least
  ``hidden_min_s`` continuously hidden, whose time to contact at that moment
  is below the robot's reaction time plus its stopping time at the braking
  limit (too late to stop for them).
- ``late_conflicts``: the late detections on a conflict course: with both
  keeping their velocities, the body gap would drop below the personal-space
  distance within that reaction-plus-stopping time. A person seen late deep in
  a room beside the robot's path is a late detection, not a late conflict.
- ``hidden_collisions`` / ``hidden_ps_entries``: the collisions and
  personal-space entries of ``sim.metrics`` (same gaps, same per-entry rule)
  with a human who, within the ``hidden_window_s`` before, was hidden from the
  robot for at least ``hidden_min_s`` without a break.
- ``blind_overspeed``: the time integral of ``max(0, v - v_safe(d))`` [m], with
  ``d`` the free distance along the robot's swept corridor ahead to the nearest
  unseen free cell reachable from the robot, and ``v_safe(d)`` the speed from
  which reaction plus braking stop within ``d``.

The backend calls ``observe`` after every sensor update and ``step`` every
physics step (after the robot moved, before the crowd reacts, as
``sim.metrics.EpisodeMetrics``). Arrays cover every crowd slot; a slot whose
id changes (a human re-entering) starts fresh. docs/METRICS.md gives the
definitions and the reasons for them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from planner.state import GridSpec
from sim.metrics import CONTACT_GAP_M, PERSONAL_SPACE_M

#: Default reaction time of the robot: sensing, planning and actuation delay [s].
REACTION_S = 0.3
#: A human counts as hidden after this long unseen without a break [s].
HIDDEN_MIN_S = 0.5
#: Window before a contact in which the human must have been hidden [s].
HIDDEN_WINDOW_S = 2.0
#: Extra corridor length searched beyond the distance that can matter before the next update [m].
_CORRIDOR_MARGIN_M = 0.1
#: The corridor searched covers what can matter before the next sensor update, assumed to come
#: within this many times the last update interval ...
_LOOKAHEAD_INTERVALS = 2.0
#: ... and no less than this [s].
_LOOKAHEAD_MIN_S = 0.2
#: Tolerance on sampled times [s].
_EPS_S = 1e-9


def stopping_distance_m(v_mps: float | np.ndarray, reaction_s: float, brake_mps2: float) -> float | np.ndarray:
    """Distance covered while reacting at ``v`` and then braking to rest at ``brake_mps2`` [m]."""
    v = np.abs(v_mps)
    result: float | np.ndarray = v * reaction_s + v * v / (2.0 * brake_mps2)
    return result


def safe_speed_mps(d_m: float, reaction_s: float, brake_mps2: float) -> float:
    """Largest speed from which reaction plus braking stop within ``d_m`` [m/s] (inf for ``d = inf``).

    Solves ``v * t_r + v^2 / (2 a) = d`` for ``v >= 0``.
    """
    if not math.isfinite(d_m):
        return math.inf
    d = max(float(d_m), 0.0)
    a, t = brake_mps2, reaction_s
    return a * (math.sqrt(t * t + 2.0 * d / a) - t)


class BlindMetrics:
    """Accumulates one episode's leap-blind metrics.

    Args:
        grid: geometry of ``static_occupied`` and of the visibility grids.
        static_occupied: ``(rows, cols)`` bool, the static map (walls, rooms, boxes).
        brake_mps2: the robot's braking (deceleration) limit [m/s^2], > 0.
        v_max_mps: the robot's top speed [m/s] (bounds the corridor searched), > 0.
        accel_mps2: the robot's acceleration limit [m/s^2] (bounds the corridor searched);
            None: the same as ``brake_mps2``.
        reaction_s: the robot's reaction time [s], >= 0 (default ``REACTION_S``).
        hidden_min_s: continuous unseen time that makes a human hidden [s].
        hidden_window_s: how far before a contact the hiding may lie [s].

    Raises:
        ValueError: non-positive braking limit or top speed, negative times.
    """

    def __init__(
        self,
        grid: GridSpec,
        static_occupied: np.ndarray,
        *,
        brake_mps2: float,
        v_max_mps: float,
        accel_mps2: float | None = None,
        reaction_s: float = REACTION_S,
        hidden_min_s: float = HIDDEN_MIN_S,
        hidden_window_s: float = HIDDEN_WINDOW_S,
    ) -> None:
        if not (brake_mps2 > 0 and v_max_mps > 0):
            raise ValueError(f"brake_mps2 and v_max_mps must be > 0, got {brake_mps2}, {v_max_mps}")
        if reaction_s < 0 or hidden_min_s < 0 or hidden_window_s < hidden_min_s:
            raise ValueError("reaction_s, hidden_min_s must be >= 0 and hidden_window_s >= hidden_min_s")
        self.grid = grid
        self.brake_mps2 = float(brake_mps2)
        self.reaction_s = float(reaction_s)
        self.hidden_min_s = float(hidden_min_s)
        self.hidden_window_s = float(hidden_window_s)
        self.v_max_mps = float(v_max_mps)
        self.accel_mps2 = self.brake_mps2 if accel_mps2 is None else float(accel_mps2)
        if not self.accel_mps2 > 0:
            raise ValueError(f"accel_mps2 must be > 0, got {accel_mps2}")
        self._last_observe_s = -math.inf
        self._lookahead_s = _LOOKAHEAD_MIN_S
        # Free-space components, once per static map (4-connected: no leaks through diagonal wall cells).
        labels, _ = ndimage.label(~np.asarray(static_occupied, dtype=bool))
        self._labels: np.ndarray = labels
        self._robot_label = 0
        self._reach_label = 0
        self._reach = np.zeros(0, dtype=bool)
        self._cx, self._cy = grid.cell_centres()
        self.late_detections = 0
        self.late_conflicts = 0
        self.hidden_collisions = 0
        self.hidden_ps_entries = 0
        self.blind_overspeed_m = 0.0
        self._resize(0)
        # Latest sensor reading's free distance ahead, and the pose it was measured from.
        self._d_obs_m = float("inf")
        self._obs_xy_W = (0.0, 0.0)
        self._obs_dir_W = (1.0, 0.0)

    def _resize(self, n: int) -> None:
        self._ids = np.full(n, -1, dtype=np.int64)
        self._seen = np.zeros(n, dtype=bool)
        self._ever_seen = np.zeros(n, dtype=bool)
        self._hidden_since_s = np.full(n, -np.inf)
        self._long_spell_end_s = np.full(n, -np.inf)
        self._in_contact = np.zeros(n, dtype=bool)
        self._in_ps = np.zeros(n, dtype=bool)
        self._any_in_ps = False

    def _sync_ids(self, human_ids: np.ndarray, time_s: float) -> None:
        """Start fresh on slots whose human changed (a new id entering): unseen since ``time_s``."""
        if len(human_ids) != len(self._ids):
            self._resize(len(human_ids))
        fresh = human_ids != self._ids
        if np.any(fresh):
            self._seen[fresh] = False
            self._ever_seen[fresh] = False
            self._hidden_since_s[fresh] = time_s
            self._long_spell_end_s[fresh] = -np.inf
            self._in_contact[fresh] = False
            self._in_ps[fresh] = False
            self._any_in_ps = bool(self._in_ps.any())
            self._ids = human_ids.copy()

    # -- per sensor update ---------------------------------------------------
    def observe(
        self,
        time_s: float,
        robot_xy_W: np.ndarray,
        robot_theta_rad: float,
        robot_v_mps: float,
        robot_radius_m: float,
        human_ids: np.ndarray,
        humans_W: np.ndarray,
        human_velocities_W: np.ndarray,
        radii_m: np.ndarray,
        seen: np.ndarray,
        visible: np.ndarray,
    ) -> None:
        """Fold in one sensor update.

        Args:
            time_s: time of the reading [s].
            robot_xy_W: ``(2,)`` [m] robot centre.
            robot_theta_rad: robot heading [rad].
            robot_v_mps: robot forward speed [m/s].
            robot_radius_m: robot body radius [m].
            human_ids: ``(N,)`` id of each crowd slot.
            humans_W: ``(N, 2)`` [m] true positions.
            human_velocities_W: ``(N, 2)`` [m/s] true velocities.
            radii_m: ``(N,)`` [m] body radii.
            seen: ``(N,)`` bool, humans the sensors see in this reading.
            visible: ``(rows, cols)`` bool, the visibility grid of this reading.
        """
        self._sync_ids(human_ids, time_s)
        robot_xy_W = np.asarray(robot_xy_W, dtype=float)
        seen = np.asarray(seen, dtype=bool)
        if not np.array_equal(seen, self._seen):  # nobody appeared or vanished: nothing to fold in
            self._fold_in_sightings(time_s, robot_xy_W, robot_theta_rad, robot_v_mps, robot_radius_m, humans_W, human_velocities_W, radii_m, seen)
        if time_s > self._last_observe_s:
            interval = time_s - self._last_observe_s
            self._lookahead_s = max(_LOOKAHEAD_INTERVALS * interval, _LOOKAHEAD_MIN_S) if math.isfinite(interval) else _LOOKAHEAD_MIN_S
            self._last_observe_s = time_s
        self._measure_free_ahead(robot_xy_W, robot_theta_rad, robot_v_mps, robot_radius_m, humans_W, radii_m, seen, visible)

    def _fold_in_sightings(
        self,
        time_s: float,
        robot_xy_W: np.ndarray,
        robot_theta_rad: float,
        robot_v_mps: float,
        robot_radius_m: float,
        humans_W: np.ndarray,
        human_velocities_W: np.ndarray,
        radii_m: np.ndarray,
        seen: np.ndarray,
    ) -> None:
        """Humans who appeared (late detections, end of hidden spells) or vanished (start of one)."""
        appear = seen & ~self._seen
        spell_s = time_s - self._hidden_since_s
        long_spell = appear & (spell_s >= self.hidden_min_s - _EPS_S)
        candidates = appear & (~self._ever_seen | long_spell)
        if np.any(candidates):
            self._count_late(candidates, robot_xy_W, robot_theta_rad, robot_v_mps, robot_radius_m, humans_W, human_velocities_W, radii_m)
        self._long_spell_end_s[long_spell] = time_s
        self._hidden_since_s[~seen & self._seen] = time_s
        self._seen = seen.copy()
        self._ever_seen |= seen

    def _count_late(
        self,
        candidates: np.ndarray,
        robot_xy_W: np.ndarray,
        robot_theta_rad: float,
        robot_v_mps: float,
        robot_radius_m: float,
        humans_W: np.ndarray,
        human_velocities_W: np.ndarray,
        radii_m: np.ndarray,
    ) -> None:
        """Count the candidates whose time to contact is below reaction plus stopping time."""
        idx = np.flatnonzero(candidates)
        rel = humans_W[idx] - robot_xy_W
        dist = np.hypot(rel[:, 0], rel[:, 1])
        gap = np.maximum(dist - radii_m[idx] - robot_radius_m, 0.0)
        robot_vel = robot_v_mps * np.array([np.cos(robot_theta_rad), np.sin(robot_theta_rad)])
        rel_vel = human_velocities_W[idx] - robot_vel
        with np.errstate(divide="ignore", invalid="ignore"):
            closing = -np.einsum("ij,ij->i", rel, rel_vel) / dist
            ttc = np.where(closing > 0, gap / closing, np.inf)
        ttc = np.where(dist > 0, ttc, 0.0)
        need = self.reaction_s + abs(robot_v_mps) / self.brake_mps2
        late = ttc < need
        self.late_detections += int(np.count_nonzero(late))
        # Closest approach at constant velocities within the time the robot needs to stop.
        speed2 = np.einsum("ij,ij->i", rel_vel, rel_vel)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_min = np.where(speed2 > 0, -np.einsum("ij,ij->i", rel, rel_vel) / speed2, 0.0)
        t_min = np.clip(t_min, 0.0, need)
        closest = rel + rel_vel * t_min[:, None]
        gap_min = np.hypot(closest[:, 0], closest[:, 1]) - radii_m[idx] - robot_radius_m
        self.late_conflicts += int(np.count_nonzero(late & (gap_min < PERSONAL_SPACE_M)))

    def corridor_length_m(self, robot_v_mps: float) -> float:
        """Corridor length searched ahead of the robot's front [m].

        Unseen space farther than the stopping distance from the highest speed
        reachable before the next sensor update, plus the distance driven until
        then, cannot make ``v > v_safe(d)`` before that update: the search stops
        there (the next update is assumed within ``_LOOKAHEAD_INTERVALS`` times
        the last interval, at least ``_LOOKAHEAD_MIN_S``).
        """
        t = self._lookahead_s
        v = min(abs(robot_v_mps) + self.accel_mps2 * t, max(self.v_max_mps, abs(robot_v_mps)))
        return float(stopping_distance_m(v, self.reaction_s, self.brake_mps2)) + v * t + _CORRIDOR_MARGIN_M

    def _measure_free_ahead(
        self,
        robot_xy_W: np.ndarray,
        robot_theta_rad: float,
        robot_v_mps: float,
        robot_radius_m: float,
        humans_W: np.ndarray,
        radii_m: np.ndarray,
        seen: np.ndarray,
        visible: np.ndarray,
    ) -> None:
        """Free distance from the robot's front to the nearest unseen reachable free cell in its corridor."""
        sign = -1.0 if robot_v_mps < 0 else 1.0
        ux, uy = sign * math.cos(robot_theta_rad), sign * math.sin(robot_theta_rad)
        x, y = float(robot_xy_W[0]), float(robot_xy_W[1])
        self._obs_xy_W = (x, y)
        self._obs_dir_W = (ux, uy)
        self._d_obs_m = math.inf
        reach = self._reachable(robot_xy_W, robot_radius_m)
        if reach is None:
            return
        # Cells of the corridor's bounding box [0, L] x [-r, r] (robot frame) that are unseen and reachable.
        g = self.grid
        length, r = self.corridor_length_m(robot_v_mps) + robot_radius_m, robot_radius_m
        xs = (x - abs(uy) * r + min(0.0, ux * length), x + abs(uy) * r + max(0.0, ux * length))
        ys = (y - abs(ux) * r + min(0.0, uy * length), y + abs(ux) * r + max(0.0, uy * length))
        c0 = max(int(math.floor((xs[0] - g.origin_x_m) / g.resolution_m)), 0)
        c1 = min(int(math.floor((xs[1] - g.origin_x_m) / g.resolution_m)) + 1, g.cols)
        r0 = max(int(math.floor((ys[0] - g.origin_y_m) / g.resolution_m)), 0)
        r1 = min(int(math.floor((ys[1] - g.origin_y_m) / g.resolution_m)) + 1, g.rows)
        if c1 <= c0 or r1 <= r0:
            return
        # Along and across the heading, separably: (rows, 1) + (1, cols).
        ex = self._cx[c0:c1] - x
        ey = (self._cy[r0:r1] - y)[:, None]
        along = ey * uy + ex * ux
        across = ey * ux - ex * uy
        blind = (reach[r0:r1, c0:c1] > visible[r0:r1, c0:c1]) & (along >= 0) & (along <= length) & (np.abs(across) <= r)
        if not blind.any():
            return
        # Cells under a seen human's body are known to be that human, not unseen free space
        # (only bodies that reach into the corridor can cover a cell of it).
        idx = np.flatnonzero(seen)
        hx, hy, hr = humans_W[idx, 0] - x, humans_W[idx, 1] - y, radii_m[idx]
        h_along = hx * ux + hy * uy
        h_in = (h_along >= -hr) & (h_along <= length + hr) & (np.abs(hy * ux - hx * uy) <= r + hr)
        res = g.resolution_m
        for i in np.flatnonzero(h_in):
            # The disc's bounding box, in window cells.
            b0 = max(int((x + hx[i] - hr[i] - g.origin_x_m) / res) - c0, 0)
            b1 = min(int((x + hx[i] + hr[i] - g.origin_x_m) / res) + 1 - c0, c1 - c0)
            a0 = max(int((y + hy[i] - hr[i] - g.origin_y_m) / res) - r0, 0)
            a1 = min(int((y + hy[i] + hr[i] - g.origin_y_m) / res) + 1 - r0, r1 - r0)
            if b1 > b0 and a1 > a0:
                qx = ex[b0:b1] - hx[i]
                qy = ey[a0:a1] - hy[i]
                blind[a0:a1, b0:b1] &= qx * qx + qy * qy > hr[i] * hr[i]
        nearest = float(np.where(blind, along, math.inf).min())
        if nearest < math.inf:
            self._d_obs_m = max(nearest - r, 0.0)

    def _reachable(self, robot_xy_W: np.ndarray, robot_radius_m: float) -> np.ndarray | None:
        """Free cells in the robot's free-space component, ``(rows, cols)`` bool (None when off the map)."""
        label = self._robot_component(robot_xy_W, robot_radius_m)
        if label == 0:
            return None
        if label != self._reach_label:
            self._reach = self._labels == label
            self._reach_label = label
        return self._reach

    def _robot_component(self, robot_xy_W: np.ndarray, robot_radius_m: float) -> int:
        """Label of the free-space component the robot is in (the last one found when on an occupied cell)."""
        g = self.grid
        col = math.floor((float(robot_xy_W[0]) - g.origin_x_m) / g.resolution_m)
        row = math.floor((float(robot_xy_W[1]) - g.origin_y_m) / g.resolution_m)
        if 0 <= row < g.rows and 0 <= col < g.cols:
            label = int(self._labels[row, col])
            if label == 0:
                k = int(np.ceil(robot_radius_m / g.resolution_m))
                patch = self._labels[max(row - k, 0):row + k + 1, max(col - k, 0):col + k + 1]
                free = patch[patch > 0]
                label = int(np.bincount(free).argmax()) if len(free) else 0
            if label:
                self._robot_label = label
        return self._robot_label

    # -- per physics step ----------------------------------------------------
    def step(
        self,
        dt_s: float,
        time_s: float,
        robot_xy_W: np.ndarray,
        robot_v_mps: float,
        robot_radius_m: float,
        human_ids: np.ndarray,
        humans_W: np.ndarray,
        radii_m: np.ndarray,
    ) -> None:
        """Fold in one physics step: hidden contacts and the overspeed integral.

        Args:
            dt_s: step length [s].
            time_s: time at which contacts are judged (end of the step) [s].
            robot_xy_W: ``(2,)`` [m] robot centre after the step.
            robot_v_mps: robot forward speed [m/s].
            robot_radius_m: robot body radius [m].
            human_ids, humans_W, radii_m: crowd slots as in ``observe``.
        """
        if self._d_obs_m < math.inf:
            (x0, y0), (ux, uy) = self._obs_xy_W, self._obs_dir_W
            travelled = (float(robot_xy_W[0]) - x0) * ux + (float(robot_xy_W[1]) - y0) * uy
            v_safe = safe_speed_mps(self._d_obs_m - travelled, self.reaction_s, self.brake_mps2)
            self.blind_overspeed_m += max(0.0, abs(robot_v_mps) - v_safe) * dt_s
        if len(humans_W) == 0:
            return
        d = humans_W - robot_xy_W
        gap = np.hypot(d[:, 0], d[:, 1]) - radii_m - robot_radius_m
        in_ps = gap < PERSONAL_SPACE_M
        if not (self._any_in_ps or in_ps.any()):
            return  # nobody inside a bubble, before or now: no entries, state stays all False
        self._sync_ids(human_ids, time_s)
        contact = gap < CONTACT_GAP_M
        enter_contact = contact & ~self._in_contact
        enter_ps = in_ps & ~self._in_ps
        self._in_contact, self._in_ps = contact, in_ps
        self._any_in_ps = bool(in_ps.any())
        if np.any(enter_contact | enter_ps):
            hidden = self.hidden_recently(time_s)
            self.hidden_collisions += int(np.count_nonzero(enter_contact & hidden))
            self.hidden_ps_entries += int(np.count_nonzero(enter_ps & hidden))

    def hidden_recently(self, time_s: float) -> np.ndarray:
        """``(N,)`` bool: hidden at least ``hidden_min_s`` without a break within ``hidden_window_s`` before ``time_s``.

        True when the human is unseen now and has been for ``hidden_min_s``, or
        when a spell of at least ``hidden_min_s`` ended no earlier than
        ``time_s - (hidden_window_s - hidden_min_s)`` (so that at least
        ``hidden_min_s`` of it lies inside the window). A human not yet seen has
        been hidden since it first appeared to this object (episode start, or
        its entry into the hallway).
        """
        ongoing = ~self._seen & (time_s - self._hidden_since_s >= self.hidden_min_s - _EPS_S)
        recent = time_s - self._long_spell_end_s <= self.hidden_window_s - self.hidden_min_s + _EPS_S
        result: np.ndarray = ongoing | recent
        return result

    def as_dict(self) -> dict[str, float | int]:
        """The five metrics, flat and JSON-able (see the module docstring and docs/METRICS.md)."""
        return {
            "late_detections": self.late_detections,
            "late_conflicts": self.late_conflicts,
            "hidden_collisions": self.hidden_collisions,
            "hidden_ps_entries": self.hidden_ps_entries,
            "blind_overspeed": round(self.blind_overspeed_m, 6),
        }
