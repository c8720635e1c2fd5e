"""A vectorised social-force crowd walking a hallway both ways.

Each human ``i`` follows Helbing & Molnár, "Social force model for pedestrian
dynamics" (Phys. Rev. E 51, 1995):

    dv_i/dt = (v0_i e_i - v_i) / tau                              (driving)
            + sum_j w(phi_ij) A exp((r_i + r_j - d_ij) / B) n_ij    (other agents, incl. the robot)
            + sum_walls A_w exp(-(c_iw) / B_w) n_iw                  (walls and boxes)

with the anisotropic field-of-view weight ``w(phi) = lam + (1 - lam)(1 + cos phi)/2``
(``phi`` is the angle between i's heading and the direction to j), so people
react more to what is ahead of them than to what is behind. The desired
direction ``e_i`` points to the human's exit end and is tilted towards a lane
centre ``lane_y_i``: in two-way traffic that is the right-hand half of the
hallway, which is what makes lanes form. A human with a slower (or standing)
body ahead in their way aims beside it instead, on its left, to overtake it;
forces alone would have them press into it from behind. The robot enters both
the sum and the overtaking rule like any other agent, so a robot that cuts
someone off, or stands in their way, makes them steer.

After integrating, a hard projection separates overlapping bodies and keeps
everyone inside the walls, so nobody walks through anyone or anything even
when forces are not strong enough on their own.

Counterfactual bookkeeping for the human-path-change metric: ``robot_deviation_W``
integrates the robot's own term with the same relaxation as the driving term,
``d(dv)/dt = a_robot - dv / tau``: to first order, the difference between a
human's velocity and the velocity they would have had without the robot.
``a_robot`` is the robot's social-force term plus, while a human overtakes
the robot, the change in their driving term against aiming for their lane.

Standing humans (desired speed ~0) are held to their spot by a weak spring,
so they step aside when pressed and return, instead of creeping away under the
far tails of the exponential forces.

Humans that reach their exit end are removed and re-enter at their entry end
(same direction and speed, new id) once there is room, which holds the density.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.world import Hallway


@dataclass(frozen=True)
class CrowdParams:
    """Social-force parameters (units per unit mass).

    Attributes:
        tau_s: relaxation time of the driving term [s].
        agent_strength_mps2: A, agent repulsion at contact [m/s^2].
        agent_range_m: B, agent repulsion decay length [m].
        fov_lambda: lam in [0, 1], weight of what is straight behind.
        wall_strength_mps2: A_w, wall repulsion at contact [m/s^2].
        wall_range_m: B_w, wall repulsion decay length [m].
        lane_gain_per_m: lateral tilt of the desired direction per metre off the lane centre.
        max_speed_factor: speed cap as a multiple of the desired speed.
        min_speed_cap_mps: speed cap floor, so standing people can step aside [m/s].
        projection_iterations: most passes of the overlap projection per step.
        projection_tolerance_m: overlap left after which projection passes stop [m].
        spawn_clearance_m: free gap needed around a re-entering human [m].
        overtake_lookahead_m: how far ahead a slower body makes a human overtake it [m].
        overtake_margin_mps: how much slower than a human's desired speed that body must be [m/s].
        respawn_every_s: how often humans waiting at an end retry entering [s].
        anchor_gain_per_s2: spring pulling standing humans (desired speed ~0)
            back to their spot, so they step aside and return instead of creeping
            away under weak far-field forces [1/s^2].
    """

    tau_s: float = 0.5
    agent_strength_mps2: float = 2.1
    agent_range_m: float = 0.3
    fov_lambda: float = 0.35
    wall_strength_mps2: float = 5.0
    wall_range_m: float = 0.15
    lane_gain_per_m: float = 0.8
    max_speed_factor: float = 1.3
    min_speed_cap_mps: float = 0.5
    projection_iterations: int = 20
    projection_tolerance_m: float = 0.002
    spawn_clearance_m: float = 0.4
    anchor_gain_per_s2: float = 2.0
    respawn_every_s: float = 0.2
    overtake_lookahead_m: float = 2.5
    overtake_margin_mps: float = 0.2

    def __post_init__(self) -> None:
        if not self.tau_s > 0:
            raise ValueError(f"tau_s must be > 0, got {self.tau_s}")
        if not 0.0 <= self.fov_lambda <= 1.0:
            raise ValueError(f"fov_lambda must be in [0, 1], got {self.fov_lambda}")
        if self.agent_range_m <= 0 or self.wall_range_m <= 0:
            raise ValueError("agent_range_m and wall_range_m must be > 0")


#: Extra gap [m] under which a pair is checked for overlap after a step
#: (covers the robot pushing a human into a neighbour).
_PROJECTION_MARGIN_M = 0.4
#: A body coming towards a human faster than this is oncoming, not overtaken [m/s].
_ONCOMING_MPS = 0.3
#: How far ahead a box makes a human pick a side to pass it [m].
_DETOUR_LOOKAHEAD_M = 3.0
#: x where inactive (waiting to re-enter) humans are parked, far from everything [m].
_PARKED_X_M = -1.0e4


class Crowd:
    """Humans as flat arrays; ``step`` advances all of them at once.

    Args:
        hallway: the world they walk in.
        positions_W: ``(N, 2)`` [m] initial positions.
        directions: ``(N,)`` +1 (walking to +x) or -1.
        desired_speeds_mps: ``(N,)`` [m/s], >= 0.
        lane_y_m: ``(N,)`` [m] lane centre each human drifts to.
        radii_m: ``(N,)`` [m] body radii.
        rng: generator for re-entry positions.
        params: social-force parameters.
        respawn: re-enter humans at their entry end when they leave.
    """

    def __init__(
        self,
        hallway: Hallway,
        positions_W: np.ndarray,
        directions: np.ndarray,
        desired_speeds_mps: np.ndarray,
        lane_y_m: np.ndarray,
        radii_m: np.ndarray,
        rng: np.random.Generator,
        params: CrowdParams | None = None,
        respawn: bool = True,
    ) -> None:
        self.hallway = hallway
        self.params = params or CrowdParams()
        self.rng = rng
        self.respawn = respawn
        n = len(positions_W)
        self.positions_W = np.array(positions_W, dtype=float).reshape(n, 2)
        self.directions = np.asarray(directions, dtype=float).reshape(n).copy()
        self.desired_speeds_mps = np.asarray(desired_speeds_mps, dtype=float).reshape(n).copy()
        if np.any(self.desired_speeds_mps < 0):
            raise ValueError("desired speeds must be >= 0")
        self.lane_y_m = np.asarray(lane_y_m, dtype=float).reshape(n).copy()
        self.radii_m = np.asarray(radii_m, dtype=float).reshape(n).copy()
        self.velocities_W = np.zeros((n, 2))
        self.velocities_W[:, 0] = self.directions * self.desired_speeds_mps
        self.anchors_W = self.positions_W.copy()
        self.ids = np.arange(n, dtype=np.int64)
        self._next_id = n
        self.active = np.ones(n, dtype=bool)
        self.robot_accel_W = np.zeros((n, 2))
        self.robot_deviation_W = np.zeros((n, 2))
        self.total_accel_W = np.zeros((n, 2))
        self._since_entry_try_s = 0.0
        self._pair_cache_key: tuple[bytes, float | None] | None = None
        self._pair_cache: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 0)), np.zeros((0, 0)))

    @property
    def size(self) -> int:
        """Number of human slots (active or waiting to re-enter)."""
        return len(self.ids)

    def desired_directions(self, target_y_m: np.ndarray | None = None) -> np.ndarray:
        """Unit desired directions ``(N, 2)``: towards the exit, tilted to a target lateral position.

        Args:
            target_y_m: ``(N,)`` [m] where each human steers to; None: their lane
                centre, moved aside for boxes in the way.
        """
        p = self.params
        if target_y_m is None:
            target_y_m = self.lane_y_m if len(self.hallway.boxes) == 0 else self._detour_lanes()
        target_y = target_y_m
        e = np.empty_like(self.positions_W)
        e[:, 0] = self.directions
        e[:, 1] = p.lane_gain_per_m * (target_y - self.positions_W[:, 1])
        e /= np.sqrt(e[:, 0] ** 2 + e[:, 1] ** 2)[:, None]
        return e

    def _overtake_targets(
        self,
        lanes: np.ndarray,
        dx: np.ndarray,
        dy: np.ndarray,
        oy: np.ndarray,
        reach: np.ndarray,
        ovx: np.ndarray,
        with_robot: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lateral targets ``(N,)`` [m] and which humans are overtaking the robot ``(N,)``.

        A human whose way ahead (within ``overtake_lookahead_m``, laterally
        within both radii plus 0.1 m) holds a body standing or moving their way
        more than ``overtake_margin_mps`` slower than they want to walk aims to
        pass the nearest such body on its left (the overtaking side in keep-right
        traffic), or on its right when the left does not fit. Forces alone would
        have them press into it from behind.
        """
        p = self.params
        n = len(lanes)
        d = self.directions[:, None]
        ahead = -dx * d
        along = ovx[None, :] * d
        # Standing or walking the same way, but slower (oncoming people are met by keeping right).
        slower = (along > -_ONCOMING_MPS) & (along < self.desired_speeds_mps[:, None] - p.overtake_margin_mps)
        block = (ahead > 0) & (ahead < p.overtake_lookahead_m) & (np.abs(dy) < reach + 0.1) & slower
        rows = np.flatnonzero(block.any(axis=1) & self.active)
        target = lanes.copy()
        by_robot = np.zeros(n, dtype=bool)
        if len(rows) == 0:
            return target, by_robot
        j = np.argmin(np.where(block[rows], ahead[rows], np.inf), axis=1)
        side = self.directions[rows]
        offset = reach[rows, j] + 0.15
        limit = self.hallway.half_width_m - self.radii_m[rows]
        left = oy[j] + side * offset
        right = oy[j] - side * offset
        want = np.where(np.abs(left) <= limit, left, np.where(np.abs(right) <= limit, right, lanes[rows]))
        target[rows] = want
        if with_robot:
            by_robot[rows] = (j == n) & (want != lanes[rows])
        return target, by_robot

    def _detour_lanes(self) -> np.ndarray:
        """Lane centres, moved beside any box that blocks a human's way in the next few metres.

        Forces alone leave a human stuck in front of a box that sits squarely in
        their lane; like a person choosing a side, they aim past the side of the
        box with more room instead.
        """
        pos, r = self.positions_W, self.radii_m
        boxes = self.hallway.boxes
        h = self.hallway.half_width_m
        ahead = np.where(self.directions[:, None] > 0, boxes[None, :, 0] - pos[:, 0:1], pos[:, 0:1] - boxes[None, :, 2])
        behind_end = np.where(self.directions[:, None] > 0, boxes[None, :, 2] - pos[:, 0:1], pos[:, 0:1] - boxes[None, :, 0])
        soon = (ahead < _DETOUR_LOOKAHEAD_M) & (behind_end > -r[:, None])
        margin = r[:, None] + 0.1
        lane = self.lane_y_m[:, None]
        blocks = soon & (boxes[None, :, 1] - margin < lane) & (lane < boxes[None, :, 3] + margin)
        target = self.lane_y_m.copy()
        if not blocks.any():
            return target
        room_above = h - boxes[:, 3]
        room_below = boxes[:, 1] + h
        above = np.broadcast_to(boxes[None, :, 3] + margin, blocks.shape)
        below = np.broadcast_to(boxes[None, :, 1] - margin, blocks.shape)
        side = np.where((room_above >= room_below)[None, :], above, below)
        i, b = np.nonzero(blocks)
        target[i] = side[i, b]
        return target

    def step(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray | None = None,
        robot_velocity_W: np.ndarray | None = None,
        robot_radius_m: float = 0.3,
    ) -> None:
        """Advance every active human by ``dt_s`` [s], reacting to the robot if given.

        Args:
            dt_s: step [s].
            robot_xy_W: ``(2,)`` [m] robot centre, or None for a crowd alone.
            robot_velocity_W: ``(2,)`` [m/s]; unused by this circular force
                (which reads positions only), kept so callers pass the full robot state.
            robot_radius_m: robot body radius [m].
        """
        p = self.params
        n = self.size
        pos = self.positions_W
        vel = self.velocities_W
        act = self.active
        # Others: humans plus (optionally) the robot as the last column. Parked
        # (inactive) humans sit far away, so the exponential makes their terms
        # vanish without masking.
        with_robot = robot_xy_W is not None
        if robot_xy_W is not None:
            ox = np.append(pos[:, 0], robot_xy_W[0])
            oy = np.append(pos[:, 1], robot_xy_W[1])
        else:
            ox, oy = pos[:, 0], pos[:, 1]
        gain, reach = self._pair_constants(robot_radius_m if with_robot else None)
        dx = pos[:, 0:1] - ox[None, :]
        dy = pos[:, 1:2] - oy[None, :]
        dist = np.sqrt(dx * dx + dy * dy)
        np.fill_diagonal(dist[:, :n], np.inf)
        np.maximum(dist, 1e-6, out=dist)
        inv = 1.0 / dist

        # Driving term towards the lane, or beside a slower body ahead to overtake it.
        lanes = self.lane_y_m if len(self.hallway.boxes) == 0 else self._detour_lanes()
        if robot_xy_W is not None:
            rv = np.zeros(2) if robot_velocity_W is None else robot_velocity_W
            ovx = np.append(vel[:, 0], rv[0])
        else:
            ovx = vel[:, 0]
        target, by_robot = self._overtake_targets(lanes, dx, dy, oy, reach, ovx, with_robot)
        e = self.desired_directions(target)
        v0 = self.desired_speeds_mps[:, None]
        accel = (v0 * e - vel) / p.tau_s
        standing = self.desired_speeds_mps < 0.05
        if np.any(standing):
            accel[standing] -= p.anchor_gain_per_s2 * (pos[standing] - self.anchors_W[standing])

        # Field of view: heading is the velocity when moving, else the desired direction.
        speed = np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2)
        moving = speed > 0.1
        safe_speed = np.where(moving, speed, 1.0)
        hx = np.where(moving, vel[:, 0] / safe_speed, e[:, 0])
        hy = np.where(moving, vel[:, 1] / safe_speed, e[:, 1])
        # w = lam + (1 - lam)(1 + cos phi)/2 with cos phi = -(unit . heading).
        c1 = 0.5 * (1.0 - p.fov_lambda)
        weight = (p.fov_lambda + c1) - c1 * (dx * hx[:, None] + dy * hy[:, None]) * inv
        # Force / distance, so that multiplying by (dx, dy) gives the vector.
        scale = gain * np.exp(dist * (-1.0 / p.agent_range_m)) * weight * inv
        fx = scale * dx
        fy = scale * dy
        accel[:, 0] += fx.sum(axis=1)
        accel[:, 1] += fy.sum(axis=1)
        if with_robot:
            self.robot_accel_W[:, 0] = fx[:, -1]
            self.robot_accel_W[:, 1] = fy[:, -1]
            if np.any(by_robot):
                # Steering around the robot is the robot's doing too: the change of
                # the driving term against aiming for the lane as if it were absent.
                e_lane = self.desired_directions(lanes)
                self.robot_accel_W[by_robot] += (v0[by_robot] * (e[by_robot] - e_lane[by_robot])) / p.tau_s
        else:
            self.robot_accel_W[:] = 0.0
        pair_gaps = dist[:, :n] - reach[:, :n]

        # Walls (two lines) and boxes.
        h = self.hallway.half_width_m
        c_top = h - pos[:, 1] - self.radii_m
        c_bot = pos[:, 1] + h - self.radii_m
        accel[:, 1] += p.wall_strength_mps2 * (
            np.exp(-np.maximum(c_bot, 0.0) / p.wall_range_m)
            - np.exp(-np.maximum(c_top, 0.0) / p.wall_range_m)
        )
        if len(self.hallway.boxes):
            accel += self._box_accel()

        accel[~act] = 0.0
        self.total_accel_W = accel
        self.robot_deviation_W += (self.robot_accel_W - self.robot_deviation_W / p.tau_s) * dt_s
        self.robot_deviation_W[~act] = 0.0

        vel += accel * dt_s
        cap = np.maximum(self.desired_speeds_mps * p.max_speed_factor, p.min_speed_cap_mps)
        speed = np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2)
        over = speed > cap
        vel[over] *= (cap[over] / speed[over])[:, None]
        vel[~act] = 0.0
        pos += vel * dt_s
        moved = float(np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2).max() * dt_s) if n else 0.0
        # Only pairs that were close before this step can overlap now (margin for
        # the robot shoving someone into a neighbour): project those alone.
        near = (pair_gaps < 2.0 * moved + _PROJECTION_MARGIN_M) & act[:, None] & act[None, :]
        i, j = np.nonzero(np.triu(near, 1))
        self._project(i, j, robot_xy_W, robot_radius_m)
        if self.respawn:
            self._cycle_ends(dt_s, robot_xy_W, robot_radius_m)

    def _pair_constants(self, robot_radius_m: float | None) -> tuple[np.ndarray, np.ndarray]:
        """``A exp((r_i + r_j) / B)`` and ``r_i + r_j`` for humans x (humans [+ robot]), cached."""
        key = (self.radii_m.tobytes(), robot_radius_m)
        if self._pair_cache_key != key:
            others = self.radii_m if robot_radius_m is None else np.append(self.radii_m, robot_radius_m)
            reach = self.radii_m[:, None] + others[None, :]
            gain = self.params.agent_strength_mps2 * np.exp(reach / self.params.agent_range_m)
            self._pair_cache = (gain, reach)
            self._pair_cache_key = key
        return self._pair_cache

    def _box_accel(self) -> np.ndarray:
        p = self.params
        near = self.hallway.nearest_box_points(self.positions_W)  # (N, B, 2)
        d = self.positions_W[:, None, :] - near
        dist = np.maximum(np.linalg.norm(d, axis=-1), 1e-6)
        clearance = np.maximum(dist - self.radii_m[:, None], 0.0)
        mag = p.wall_strength_mps2 * np.exp(-clearance / p.wall_range_m)
        result: np.ndarray = (mag[..., None] * d / dist[..., None]).sum(axis=1)
        return result

    def _project(self, i: np.ndarray, j: np.ndarray, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Separate overlapping bodies and clamp inside walls (hard constraints).

        Jacobi passes over the candidate pairs ``(i[k], j[k])``: each overlapping
        pair moves apart by half the overlap each; the robot does not yield, so
        a human it overlaps moves the whole overlap. Passes stop when nothing
        overlaps by more than ``projection_tolerance_m``.
        """
        pos = self.positions_W
        act = self.active
        r = self.radii_m
        n = len(r)
        h = self.hallway.half_width_m
        tol = self.params.projection_tolerance_m
        reach = r[i] + r[j]
        boxes = len(self.hallway.boxes) > 0
        for _ in range(self.params.projection_iterations):
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dist = np.maximum(np.sqrt(dx * dx + dy * dy), 1e-9)
            overlap = reach - dist
            if robot_xy_W is not None:
                rx = pos[:, 0] - robot_xy_W[0]
                ry = pos[:, 1] - robot_xy_W[1]
                rd = np.maximum(np.sqrt(rx * rx + ry * ry), 1e-9)
                ov = np.where(act, r + robot_radius_m - rd, 0.0)
            else:
                ov = np.zeros(n)
            worst = max(float(overlap.max()) if overlap.size else 0.0, float(ov.max()) if n else 0.0)
            if worst <= tol and not boxes:
                break
            push = np.where(overlap > 0, 0.5 * overlap / dist, 0.0)
            px, py = push * dx, push * dy
            pos[:, 0] += np.bincount(i, px, n) - np.bincount(j, px, n)
            pos[:, 1] += np.bincount(i, py, n) - np.bincount(j, py, n)
            hit = ov > 0
            if np.any(hit):
                pos[hit, 0] += ov[hit] * rx[hit] / rd[hit]
                pos[hit, 1] += ov[hit] * ry[hit] / rd[hit]
            if boxes:
                self._push_out_of_boxes()
            np.clip(pos[:, 1], -h + r, h - r, out=pos[:, 1])
            if worst <= tol:
                break
        np.clip(pos[:, 1], -h + r, h - r, out=pos[:, 1])

    def _push_out_of_boxes(self) -> None:
        pos = self.positions_W
        near = self.hallway.nearest_box_points(pos)
        d = pos[:, None, :] - near
        dist = np.linalg.norm(d, axis=-1)
        for b in range(near.shape[1]):
            inside = dist[:, b] < 1e-9
            ov = self.radii_m - dist[:, b]
            hit = (ov > 0) & ~inside & self.active
            pos[hit] += (ov[hit] / dist[hit, b])[:, None] * d[hit, b]
            if np.any(inside & self.active):
                x_min, y_min, x_max, y_max = self.hallway.boxes[b]
                for i in np.flatnonzero(inside & self.active):
                    # Centre inside the box: leave through the nearest side.
                    gaps = [pos[i, 1] - y_min, y_max - pos[i, 1]]
                    pos[i, 1] = y_min - self.radii_m[i] if gaps[0] < gaps[1] else y_max + self.radii_m[i]

    def _cycle_ends(self, dt_s: float, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Remove humans past their exit end; re-enter waiting ones when there is room."""
        pos = self.positions_W
        length = self.hallway.length_m
        gone = self.active & (
            ((self.directions > 0) & (pos[:, 0] > length)) | ((self.directions < 0) & (pos[:, 0] < 0.0))
        )
        if np.any(gone):
            self.active[gone] = False
            pos[gone, 0] = _PARKED_X_M
            pos[gone, 1] = 0.0
            self.velocities_W[gone] = 0.0
            self.robot_deviation_W[gone] = 0.0
        # Waiting humans retry their entry every ``respawn_every_s``, not every step.
        self._since_entry_try_s += dt_s
        if self._since_entry_try_s < self.params.respawn_every_s - 1e-9:
            return
        self._since_entry_try_s = 0.0
        waiting = np.flatnonzero(~self.active)
        for i in waiting:
            self._try_enter(int(i), robot_xy_W, robot_radius_m)

    def _try_enter(self, i: int, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        h = self.hallway.half_width_m
        r = self.radii_m[i]
        x = self.radii_m[i] if self.directions[i] > 0 else self.hallway.length_m - r
        spread = max(h - r, 0.0)
        y = float(np.clip(self.lane_y_m[i] + self.rng.uniform(-0.3, 0.3), -spread, spread))
        gap = self.params.spawn_clearance_m
        others = self.active.copy()
        d = np.hypot(self.positions_W[others, 0] - x, self.positions_W[others, 1] - y)
        if np.any(d < self.radii_m[others] + r + gap):
            return
        if robot_xy_W is not None and np.hypot(robot_xy_W[0] - x, robot_xy_W[1] - y) < robot_radius_m + r + gap:
            return
        if not self.hallway.is_free(np.array([[x, y]]), r)[0]:
            return
        self.positions_W[i] = (x, y)
        self.anchors_W[i] = (x, y)
        self.velocities_W[i] = (self.directions[i] * self.desired_speeds_mps[i], 0.0)
        self.active[i] = True
        self.ids[i] = self._next_id
        self._next_id += 1
