"""The crowd: a vectorised social-force crowd walking a hallway both ways.

This module holds the crowd's state (flat arrays over ``N`` human slots) and
one step of it, after Helbing & Molnár, "Social force model for pedestrian
dynamics" (Phys. Rev. E 51, 1995):

1. **decide** where each human wants to walk (``sim.steering``: lane centre,
   detour round a box, overtaking a slower body, the robot included);
2. **sum the force terms** (``sim.forces``): driving, anchors, agents (with the
   anisotropic field of view; the robot is one of the agents), walls,
   obstacles; the robot's share is kept apart for the metrics;
3. **integrate and project** (``Crowd._integrate``): explicit Euler, a speed
   cap, a hard projection (``sim.projection``) that separates overlapping
   bodies and keeps everyone inside the walls (forces alone do not prevent
   overlaps), and re-entry of
   humans who left at their exit end (same direction and speed, new id, once
   there is room), which holds the density.

Counterfactual bookkeeping for the human-path-change metric: ``robot_deviation_W``
integrates the robot's share of the acceleration (``ForceTerms.robot_W``) with
the same relaxation as the driving term, ``d(dv)/dt = a_robot - dv / tau``: to
first order, the difference between a human's velocity and the velocity they
would have had without the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from planner.fast import base as kernels_base
from sim import crowd_grid, forces, projection, sight, steering
from sim.fast import crowd as fast_crowd
from sim.fast import forces as fast_forces
from sim.fast import projection as fast_projection
from sim.world import Hallway

#: A routed human moves on to their next waypoint within this distance of it [m].
WAYPOINT_REACHED_M = 0.5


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
        speed_limit_mps: every person's speed at most this, whatever their desired
            speed and the cap above (None: that cap only) [m/s]; a scene's variant whose
            walkers keep within a planner's hidden-speed bound.
        projection_iterations: most passes of the overlap projection per step.
        projection_tolerance_m: overlap left after which projection passes stop [m].
        spawn_clearance_m: free gap needed around a re-entering human [m].
        overtake_lookahead_m: how far ahead a slower body makes a human overtake it [m].
        overtake_margin_mps: how much slower than a human's desired speed that body must be [m/s].
        respawn_every_s: how often humans waiting at an end retry entering [s].
        anchor_gain_per_s2: spring pulling standing humans (desired speed ~0)
            back to their spot, so they step aside and return instead of creeping
            away under weak far-field forces [1/s^2].
        robot_by_sight: humans react to the robot only once they have seen it
            (``sim.sight``); False: always (the straight-hallway trials).
        sight_half_fov_rad: half a human's field of view [rad].
        sight_range_m: how far a human notices the robot [m].
        rear_walkers: how walkers closing in on a slower body from behind behave
            (``sim.steering.REAR_WALKERS``): ``legacy`` (overtake within
            ``overtake_lookahead_m`` only), ``yield`` (slow to keep their gap and,
            for a share of them, swerve early; fitted to ETH/UCY), ``blind``
            (the stress arm: legacy, but they ignore the robot while it is ahead).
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
    speed_limit_mps: float | None = None
    projection_iterations: int = 20
    projection_tolerance_m: float = 0.002
    spawn_clearance_m: float = 0.4
    anchor_gain_per_s2: float = 2.0
    respawn_every_s: float = 0.2
    overtake_lookahead_m: float = 2.5
    overtake_margin_mps: float = 0.2
    robot_by_sight: bool = False
    sight_half_fov_rad: float = float(np.deg2rad(100.0))
    sight_range_m: float = 15.0
    rear_walkers: str = "legacy"

    def __post_init__(self) -> None:
        if self.rear_walkers not in steering.REAR_WALKERS:
            raise ValueError(f"rear_walkers must be one of {steering.REAR_WALKERS}, got {self.rear_walkers!r}")
        if not self.tau_s > 0:
            raise ValueError(f"tau_s must be > 0, got {self.tau_s}")
        if not 0.0 <= self.fov_lambda <= 1.0:
            raise ValueError(f"fov_lambda must be in [0, 1], got {self.fov_lambda}")
        if self.agent_range_m <= 0 or self.wall_range_m <= 0:
            raise ValueError("agent_range_m and wall_range_m must be > 0")


#: Extra gap [m] under which a pair is checked for overlap after a step
#: (covers the robot pushing a human into a neighbour).
_PROJECTION_MARGIN_M = 0.4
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
        routes: per slot, None (walk the hallway along x, in a lane) or a
            ``(K, 2)`` [m] polyline the human walks to its end and then leaves
            (goals across or into the hallway, round a bend). Routed humans
            never re-enter.
        depart_s: ``(N,)`` [s] when each routed human appears at its route's
            first point (before: parked); 0 for everyone present from the start.
        kernels: ``"numba"`` (compiled loops, ``sim.fast``) or
            ``"numpy"`` (the reference); None: ``planner.fast.base.BACKEND``
            (``PEEKPASS_KERNELS``). Both give bit-identical states. With
            numba, crowds of ``grid_min_humans`` slots or more in a straight
            hallway without boxes, routes or sight use the neighbour grid
            (``sim.crowd_grid``: pairs beyond 5 m dropped, under 1e-6 m/s^2 each).
        oblivious: ``(N,)`` bool, humans who never react to anyone: no force term
            moves them; they walk exactly their desired speed towards their next
            waypoint (or along their direction, unrouted), and only the hard
            projection that keeps bodies apart can push them (None: nobody).
        hold_m: ``(N,)`` [m] hold distances: such a human stands still at its
            start until the robot's centre is within this distance of
            ``hold_from_W`` and then walks (NaN: no hold; None: nobody holds).
        hold_from_W: ``(N, 2)`` [m] the points hold distances are measured from
            (None: each human's start).

    Attributes:
        last_forces: the force terms of the latest ``step`` (None before one).
        total_accel_W: ``(N, 2)`` [m/s^2] their sum, zero on parked slots.
        robot_accel_W: ``(N, 2)`` [m/s^2] the robot's share of it.
        robot_deviation_W: ``(N, 2)`` [m/s] that share, relaxed over time: the
            counterfactual velocity change the robot caused.
        aware: ``(N,)`` which humans have seen the robot (all True unless
            ``params.robot_by_sight``).
        time_s: crowd time since construction [s].
        kernels: the kernels in use, ``"numba"`` or ``"numpy"``.
        grid_min_humans: slots from which the numba kernels use the neighbour grid.
        oblivious: ``(N,)`` bool, read-only.
        holding: ``(N,)`` bool, humans still standing at their start until the robot comes near.
        released_s: ``(N,)`` [s] crowd time at which each held human was released (NaN: not yet or never held).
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
        routes: list[np.ndarray | None] | None = None,
        depart_s: np.ndarray | None = None,
        kernels: str | None = None,
        oblivious: np.ndarray | None = None,
        hold_m: np.ndarray | None = None,
        hold_from_W: np.ndarray | None = None,
    ) -> None:
        self.hallway = hallway
        self.kernels = kernels_base.resolve(self.fixed_kernels or kernels)
        if self.kernels == "numba":
            fast_crowd.warm_up()
        self.grid_min_humans = crowd_grid.GRID_MIN_HUMANS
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
        #: ``(N,)`` [m] each slot's surface gap to the robot after the last step's Euler move and
        #: before its projection pushed overlaps apart (inf without a robot or for parked slots):
        #: a human who walked into the robot shows a gap <= 0 here even though the projection
        #: leaves them touching or, once the robot moves on, clear of it.
        self.robot_gap_before_projection_m = np.full(n, np.inf)
        self.total_accel_W = np.zeros((n, 2))
        self.last_forces: forces.ForceTerms | None = None
        self._since_entry_try_s = 0.0
        self._pair_cache_key: tuple[bytes, float | None] | None = None
        self._pair_cache: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 0)), np.zeros((0, 0)))
        self.time_s = 0.0
        self._robot_xy_W: np.ndarray | None = None
        self.aware = np.ones(n, dtype=bool) if not self.params.robot_by_sight else np.zeros(n, dtype=bool)
        self.routes: list[np.ndarray | None] = [None] * n if routes is None else [
            None if r is None else np.asarray(r, dtype=float).reshape(-1, 2) for r in routes
        ]
        if len(self.routes) != n:
            raise ValueError(f"routes must have one entry per human ({n}), got {len(self.routes)}")
        self.routed = np.array([r is not None for r in self.routes], dtype=bool)
        self.routed.flags.writeable = False
        #: Whether any slot is routed (fixed at construction; checked every step).
        self._any_routed = bool(self.routed.any())
        self.route_index = np.ones(n, dtype=np.int64)
        self.depart_s = np.zeros(n) if depart_s is None else np.asarray(depart_s, dtype=float).reshape(n).copy()
        self._waiting_departure = self.routed & (self.depart_s > 0)
        for i in np.flatnonzero(self._waiting_departure):
            self._park(int(i))
        self.oblivious = np.zeros(n, dtype=bool) if oblivious is None else np.asarray(oblivious, dtype=bool).reshape(n).copy()
        self.oblivious.flags.writeable = False
        self.hold_m = np.full(n, np.nan) if hold_m is None else np.asarray(hold_m, dtype=float).reshape(n).copy()
        self.holding = np.isfinite(self.hold_m)
        self.hold_from_W = (
            self.positions_W.copy() if hold_from_W is None else np.asarray(hold_from_W, dtype=float).reshape(n, 2).copy()
        )
        self.released_s = np.full(n, np.nan)
        #: Whether any slot is oblivious or held (fixed at construction; those slots move kinematically).
        self._any_kinematic = bool(self.oblivious.any() or self.holding.any())
        self.velocities_W[self.holding] = 0.0
        self._start_model()

    #: The kernels a subclass always uses, whatever ``kernels`` says (None: ``kernels``).
    fixed_kernels: ClassVar[str | None] = None

    def _start_model(self) -> None:
        """Called once, at the end of construction: a crowd model of its own (a subclass) starts here."""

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
        target = self._lanes() if target_y_m is None else target_y_m
        return steering.desired_directions(self.positions_W, self.directions, target, self.params.lane_gain_per_m)

    def _lanes(self) -> np.ndarray:
        """Lane centres ``(N,)`` [m], moved beside boxes in the way (``sim.steering.detour_lanes``)."""
        if len(self.hallway.boxes) == 0:
            return self.lane_y_m
        return steering.detour_lanes(self.positions_W, self.radii_m, self.directions, self.lane_y_m, self.hallway)

    def step(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray | None = None,
        robot_velocity_W: np.ndarray | None = None,
        robot_radius_m: float = 0.3,
    ) -> None:
        """Advance every active human by ``dt_s`` [s], reacting to the robot if given.

        ``force_terms`` (``sim.steering`` then ``sim.forces``) are summed in
        ``ForceTerms.SUMMED`` order, then ``_integrate`` moves everyone, caps
        speeds, separates overlaps and cycles the ends.

        Args:
            dt_s: step [s].
            robot_xy_W: ``(2,)`` [m] robot centre, or None for a crowd alone.
            robot_velocity_W: ``(2,)`` [m/s]; read by the overtaking rule (is the
                robot slower than the human behind it?), not by the circular force.
            robot_radius_m: robot body radius [m].
        """
        with_robot = robot_xy_W is not None
        self._robot_xy_W = None if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
        if self._any_routed:
            self._depart(robot_xy_W, robot_radius_m)
        if self._any_kinematic:
            self._release_holds(robot_xy_W)
        if self._grid_applies(dt_s, robot_radius_m):
            self._step_grid(dt_s, robot_xy_W, robot_velocity_W, robot_radius_m)
            self.time_s += dt_s
            return
        gain, reach = self._pair_constants(robot_radius_m if with_robot else None)
        if self.kernels == "numba":
            dx, dy, dist, inv, others_y, others_vx = fast_forces.pair_geometry(
                self.positions_W, self.velocities_W, robot_xy_W, robot_velocity_W
            )
            pairs = forces.Pairs(dx, dy, dist, inv, reach, gain, others_y, others_vx, with_robot)
        else:
            pairs = forces.pair_geometry(self.positions_W, self.velocities_W, robot_xy_W, robot_velocity_W, gain, reach)
        terms = self.force_terms(pairs)
        accel = self._total(terms)
        if self._any_kinematic:
            self._drive_kinematic(accel, terms)
        self.last_forces = terms
        self.total_accel_W = accel
        self.robot_accel_W = terms.robot_W
        self._integrate(dt_s, accel, pairs, robot_xy_W, robot_radius_m)
        self.time_s += dt_s

    def _grid_applies(self, dt_s: float, robot_radius_m: float) -> bool:
        """Whether this step runs on the neighbour grid (``sim.crowd_grid``) rather than all pairs."""
        h = self.hallway
        if self.kernels != "numba" or self.size < self.grid_min_humans or not h.straight or len(h.boxes) > 0:
            return False
        if self._any_routed or self._any_kinematic or self.params.robot_by_sight or self.params.rear_walkers != "legacy":
            # The grid step carries the legacy decisions only.
            return False
        # Every pair the projection may check must lie inside the cutoff.
        p = self.params
        cap = max(float(self.desired_speeds_mps.max()) * p.max_speed_factor, p.min_speed_cap_mps)
        reach = 2.0 * max(float(self.radii_m.max()), robot_radius_m)
        return 2.0 * cap * dt_s + _PROJECTION_MARGIN_M + reach < crowd_grid.CUTOFF_M

    def _step_grid(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray | None,
        robot_velocity_W: np.ndarray | None,
        robot_radius_m: float,
    ) -> None:
        """``step`` over the neighbour grid: the same terms and rules, pairs beyond the cutoff dropped."""
        p = self.params
        pos, vel, v0, act, r = self.positions_W, self.velocities_W, self.desired_speeds_mps, self.active, self.radii_m
        grid = crowd_grid.NeighbourGrid(pos, act, r)
        lanes = self._lanes()
        target, by_robot = grid.overtake_targets(
            lanes, pos, vel, act, r, self.directions, v0, robot_xy_W, robot_velocity_W, robot_radius_m,
            self.hallway.half_width_m, p.overtake_lookahead_m, p.overtake_margin_mps, steering.ONCOMING_MPS,
        )
        e = self.desired_directions(target)
        heading = self._headings(e)
        agents, robot_social = grid.agents(
            pos, act, r, heading, robot_xy_W, robot_radius_m, p.agent_strength_mps2, p.agent_range_m, p.fov_lambda
        )
        robot = robot_social
        if by_robot.any():  # the overtaking share, as in ``forces.robot_accel``
            lane_e = self.desired_directions(lanes)
            robot[by_robot] += (v0[by_robot, None] * (e[by_robot] - lane_e[by_robot])) / p.tau_s
        driving, anchors = self._driving_anchors(e)
        terms = forces.ForceTerms(
            driving_W=driving,
            anchors_W=anchors,
            agents_W=agents,
            walls_W=self._walls(pos, p),
            obstacles_W=np.zeros((self.size, 2)),
            robot_W=robot,
        )
        accel = self._total(terms)
        self.last_forces = terms
        self.total_accel_W = accel
        self.robot_accel_W = terms.robot_W
        self._integrate(dt_s, accel, grid, robot_xy_W, robot_radius_m)

    def _total(self, terms: forces.ForceTerms) -> np.ndarray:
        """``terms.total_W()`` with parked slots zeroed."""
        if self.kernels == "numba":
            t = terms
            return fast_forces.total(t.driving_W, t.anchors_W, t.agents_W, t.walls_W, t.obstacles_W, self.active)
        accel = terms.total_W()
        accel[~self.active] = 0.0
        return accel

    def _driving_anchors(self, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The driving and anchor terms ``(N, 2)`` [m/s^2] for desired directions ``e``."""
        p = self.params
        pos, vel, v0 = self.positions_W, self.velocities_W, self.desired_speeds_mps
        if self.kernels == "numba":
            return fast_forces.driving_and_anchors(
                v0, e, vel, p.tau_s, pos, self.anchors_W, p.anchor_gain_per_s2, forces.STANDING_SPEED_MPS
            )
        return forces.driving_accel(v0, e, vel, p.tau_s), forces.anchor_accel(pos, self.anchors_W, v0, p.anchor_gain_per_s2)

    def _headings(self, e: np.ndarray) -> np.ndarray:
        """``forces.headings`` of the current velocities."""
        if self.kernels == "numba":
            return fast_forces.headings(self.velocities_W, e, forces.HEADING_MIN_SPEED_MPS)
        return forces.headings(self.velocities_W, e)

    def force_terms(self, pairs: forces.Pairs) -> forces.ForceTerms:
        """Every force term on every slot for the current state (nothing is moved).

        Args:
            pairs: pair geometry of the humans against the humans [and the robot].
        """
        p = self.params
        pos, v0 = self.positions_W, self.desired_speeds_mps
        lanes = self._lanes()
        yielding = p.rear_walkers == "yield"
        lookahead: float | np.ndarray = p.overtake_lookahead_m
        if yielding:
            swervers = steering.early_swervers(self.ids)
            lookahead = steering.swerve_lookahead_m(pairs, v0, self.directions, swervers, p.overtake_lookahead_m)
        target, by_robot = steering.overtake_targets(
            lanes,
            pairs,
            self.directions,
            v0,
            self.active,
            self.radii_m,
            self.hallway.half_width_m,
            lookahead,
            p.overtake_margin_mps,
            steering.YIELD_KEEP_SURFACE_M if yielding else 0.15,
        )
        e = self.desired_directions(target)
        if self._any_routed:
            e = self._route_directions(e)
        heading = self._headings(e)
        fast = self.kernels == "numba"
        if fast:
            weights = fast_forces.fov_weights(pairs.dx_m, pairs.dy_m, pairs.inv_dist_per_m, heading, p.fov_lambda)
        else:
            weights = forces.fov_weights(pairs, heading, p.fov_lambda)
        if p.robot_by_sight and pairs.with_robot:
            by_robot = self._unaware_ignore_robot(pairs, heading, weights, target, lanes, by_robot)
            if (target != lanes).any():
                e = self.desired_directions(target)
                if self._any_routed:
                    e = self._route_directions(e)
        if p.rear_walkers == "blind" and pairs.with_robot:
            by_robot = self._ignore_robot_ahead(pairs, weights, target, lanes, by_robot)
            e = self.desired_directions(target)
            if self._any_routed:
                e = self._route_directions(e)
        if fast:
            agents, pair_x, pair_y = fast_forces.agent_sums(
                pairs.gain_mps2, pairs.dist_m, weights, pairs.inv_dist_per_m, pairs.dx_m, pairs.dy_m, p.agent_range_m
            )
        else:
            pair_x, pair_y = forces.agent_pair_accels(pairs, weights, p.agent_range_m)
            agents = forces.agents_accel(pair_x, pair_y)
        e_lane = self.desired_directions(lanes) if by_robot.any() else None
        robot_W = forces.robot_accel(pairs, pair_x, pair_y, by_robot, v0, e, e_lane, p.tau_s)
        if yielding:
            caps, slowed_by_robot = steering.rear_yield_speeds(pairs, self.directions, v0, self.velocities_W, self.active)
            v_drive, e_drive = steering.capped_drive(v0, e, self.directions, caps)
            if slowed_by_robot.any():
                # Slowing for the robot is the robot's share of the driving term, too.
                k = slowed_by_robot
                robot_W[k] += (v_drive[k, None] * e_drive[k] - v0[k, None] * e[k]) / p.tau_s
            driving = forces.driving_accel(v_drive, e_drive, self.velocities_W, p.tau_s)
            anchors = forces.anchor_accel(pos, self.anchors_W, v0, p.anchor_gain_per_s2)
        else:
            driving, anchors = self._driving_anchors(e)
        return forces.ForceTerms(
            driving_W=driving,
            anchors_W=anchors,
            agents_W=agents,
            walls_W=self._walls(pos, p),
            obstacles_W=forces.obstacle_accel(self.hallway, pos, self.radii_m, p.wall_strength_mps2, p.wall_range_m),
            robot_W=robot_W,
        )

    def _walls(self, pos: np.ndarray, p: CrowdParams) -> np.ndarray:
        """The walls term: two wall lines for the straight hallway, the nearest wall otherwise."""
        if self.hallway.straight:
            return forces.wall_accel(pos, self.radii_m, self.hallway.half_width_m, p.wall_strength_mps2, p.wall_range_m)
        walls = forces.wall_field_accel(self.hallway, pos, self.radii_m, p.wall_strength_mps2, p.wall_range_m)
        walls[~self.active] = 0.0
        return walls

    def _route_directions(self, e: np.ndarray) -> np.ndarray:
        """``e`` with routed humans' rows pointing at their next waypoint."""
        out = e.copy()
        for i in np.flatnonzero(self.routed & self.active):
            route = self.routes[i]
            assert route is not None
            d = route[min(self.route_index[i], len(route) - 1)] - self.positions_W[i]
            norm = float(np.hypot(d[0], d[1]))
            if norm > 1e-9:
                out[i] = d / norm
        return out

    def _unaware_ignore_robot(
        self,
        pairs: forces.Pairs,
        heading: np.ndarray,
        weights: np.ndarray,
        target: np.ndarray,
        lanes: np.ndarray,
        by_robot: np.ndarray,
    ) -> np.ndarray:
        """Update who has seen the robot; those who have not feel no social force from it.

        Zeroes the robot column of ``weights`` and resets ``target`` to the lane
        for unaware humans, in place; returns ``by_robot`` without them.
        """
        p = self.params
        robot = self._robot_xy_W
        if robot is None:
            return by_robot
        now = sight.sees_robot(
            self.hallway, self.positions_W, heading, self.radii_m, self.active, robot, p.sight_half_fov_rad, p.sight_range_m
        )
        self.aware |= now
        blind = ~self.aware
        weights[blind, -1] = 0.0
        target[blind & by_robot] = lanes[blind & by_robot]
        result: np.ndarray = by_robot & ~blind
        return result

    def _ignore_robot_ahead(
        self, pairs: forces.Pairs, weights: np.ndarray, target: np.ndarray, lanes: np.ndarray, by_robot: np.ndarray
    ) -> np.ndarray:
        """The stress arm: humans with the robot ahead feel no force from it and do not overtake it.

        Zeroes their robot column of ``weights`` and resets their ``target`` to the lane, in
        place; returns ``by_robot`` without them.
        """
        ignore = steering.behind_robot(pairs, self.directions) & self.active
        weights[ignore, -1] = 0.0
        target[ignore & by_robot] = lanes[ignore & by_robot]
        result: np.ndarray = by_robot & ~ignore
        return result

    def _release_holds(self, robot_xy_W: np.ndarray | None) -> None:
        """Release the held humans the robot's centre has come within their hold distance of."""
        if robot_xy_W is None or not self.holding.any():
            return
        d = self.hold_from_W - np.asarray(robot_xy_W, dtype=float)
        near = self.holding & self.active & (np.hypot(d[:, 0], d[:, 1]) <= self.hold_m)
        if near.any():
            self.holding[near] = False
            self.released_s[near] = self.time_s
            self.velocities_W[near] = self.desired_speeds_mps[near, None] * self._walk_directions(near)

    def _walk_directions(self, mask: np.ndarray) -> np.ndarray:
        """Unit directions ``(k, 2)`` of the ``mask`` slots: to their next waypoint, or along their direction."""
        idx = np.flatnonzero(mask)
        out = np.zeros((len(idx), 2))
        out[:, 0] = self.directions[idx]
        for row, i in enumerate(idx):
            route = self.routes[i]
            if route is None:
                continue
            d = route[min(self.route_index[i], len(route) - 1)] - self.positions_W[i]
            norm = float(np.hypot(d[0], d[1]))
            if norm > 1e-9:
                out[row] = d / norm
        return out

    def _drive_kinematic(self, accel_W: np.ndarray, terms: forces.ForceTerms) -> None:
        """Held humans stand still and oblivious ones walk exactly their desired speed, in place.

        Their rows of ``accel_W`` and of the robot's share ``terms.robot_W`` are
        zeroed and their velocities set, so the Euler step moves them kinematically.
        """
        held = self.holding & self.active
        walking = self.oblivious & self.active & ~held
        kinematic = held | walking
        if not kinematic.any():
            return
        accel_W[kinematic] = 0.0
        terms.robot_W[kinematic] = 0.0
        self.velocities_W[held] = 0.0
        if walking.any():
            self.velocities_W[walking] = self.desired_speeds_mps[walking, None] * self._walk_directions(walking)

    def _depart(self, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Put routed humans whose departure time has come on their route's first point, if free."""
        due = np.flatnonzero(self._waiting_departure & (self.depart_s <= self.time_s + 1e-9))
        # Room is judged against those already walking, so a group departs abreast.
        walking = self.active.copy()
        for i in due:
            route = self.routes[i]
            assert route is not None
            x, y = float(route[0, 0]), float(route[0, 1])
            r = self.radii_m[i]
            gap = self.params.spawn_clearance_m
            d = np.hypot(self.positions_W[walking, 0] - x, self.positions_W[walking, 1] - y)
            if np.any(d < self.radii_m[walking] + r + gap):
                continue
            if robot_xy_W is not None and np.hypot(robot_xy_W[0] - x, robot_xy_W[1] - y) < robot_radius_m + r + gap:
                continue
            self.positions_W[i] = (x, y)
            self.anchors_W[i] = (x, y)
            step = route[1] - route[0]
            self.velocities_W[i] = self.desired_speeds_mps[i] * step / max(float(np.hypot(*step)), 1e-9)
            self.active[i] = True
            self.route_index[i] = 1
            self._waiting_departure[i] = False

    def _park(self, i: int) -> None:
        self.active[i] = False
        self.positions_W[i] = (_PARKED_X_M, 0.0)
        self.velocities_W[i] = 0.0
        self.robot_deviation_W[i] = 0.0

    def _advance_routes(self) -> None:
        """Move routed humans on to their next waypoint; those at their route's end leave."""
        for i in np.flatnonzero(self.routed & self.active):
            route = self.routes[i]
            assert route is not None
            k = self.route_index[i]
            if float(np.hypot(*(route[k] - self.positions_W[i]))) > WAYPOINT_REACHED_M:
                continue
            if k + 1 < len(route):
                self.route_index[i] = k + 1
            else:
                self._park(int(i))

    def _integrate(
        self,
        dt_s: float,
        accel_W: np.ndarray,
        pairs: forces.Pairs | crowd_grid.NeighbourGrid,
        robot_xy_W: np.ndarray | None,
        robot_radius_m: float,
    ) -> None:
        """Integrate and project: explicit Euler, speed cap, overlap projection, re-entry.

        Args:
            dt_s: step [s].
            accel_W: ``(N, 2)`` [m/s^2] summed force terms, zero on parked slots.
            pairs: pair geometry (or neighbour lists) before the step: its
                surface gaps choose the pairs to project.
            robot_xy_W: ``(2,)`` [m] robot centre, or None.
            robot_radius_m: robot body radius [m].
        """
        p = self.params
        act = self.active
        vel = self.velocities_W
        self.robot_deviation_W += (self.robot_accel_W - self.robot_deviation_W / p.tau_s) * dt_s
        self.robot_deviation_W[~act] = 0.0
        cap_speeds, min_cap = self._cap_basis()
        if isinstance(pairs, crowd_grid.NeighbourGrid):
            i, j = pairs.euler_and_near_pairs(
                self.positions_W, vel, accel_W, cap_speeds, act, dt_s, p.max_speed_factor,
                min_cap, _PROJECTION_MARGIN_M,
            )
        elif self.kernels == "numba":
            i, j = fast_crowd.euler_and_near_pairs(
                self.positions_W, vel, accel_W, cap_speeds, act, dt_s, p.max_speed_factor,
                min_cap, pairs.dist_m, pairs.reach_m, _PROJECTION_MARGIN_M,
            )
        else:
            i, j = self._euler_and_near_pairs(dt_s, accel_W, pairs.human_gaps_m())
        self._note_robot_gaps(robot_xy_W, robot_radius_m)
        if self.kernels == "numba" and self.hallway.straight and len(self.hallway.boxes) == 0:
            fast_projection.project_straight(
                self.positions_W, self.radii_m, act, i, j, robot_xy_W, robot_radius_m, self.hallway.half_width_m,
                p.projection_tolerance_m, p.projection_iterations,
            )
        else:
            projection.project(
                self.positions_W, self.radii_m, act, self.hallway, i, j, robot_xy_W, robot_radius_m,
                p.projection_tolerance_m, p.projection_iterations,
            )
        if self._any_routed:
            self._advance_routes()
        if self.respawn:
            self._cycle_ends(dt_s, robot_xy_W, robot_radius_m)

    def _cap_basis(self) -> tuple[np.ndarray, float]:
        """The speeds and floor the Euler step's cap ``max(v factor, floor)`` is taken from.

        Without ``speed_limit_mps`` they are the desired speeds and ``min_speed_cap_mps``.
        With a limit L, ``min(v, L / factor)`` and ``min(floor, L)``: the cap becomes
        ``min(max(v factor, floor), L)``, so the compiled steps need no other argument.
        """
        p = self.params
        if p.speed_limit_mps is None:
            return self.desired_speeds_mps, p.min_speed_cap_mps
        limit = float(p.speed_limit_mps)
        return np.minimum(self.desired_speeds_mps, limit / p.max_speed_factor), min(p.min_speed_cap_mps, limit)

    def _note_robot_gaps(self, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Keep ``robot_gap_before_projection_m`` for the positions just integrated."""
        gaps = self.robot_gap_before_projection_m
        if robot_xy_W is None:
            gaps.fill(np.inf)
            return
        d = self.positions_W - robot_xy_W
        np.subtract(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]), self.radii_m + robot_radius_m, out=gaps)
        gaps[~self.active] = np.inf

    def _euler_and_near_pairs(
        self, dt_s: float, accel_W: np.ndarray, human_gaps_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Explicit Euler and speed cap in place; the pairs ``(i, j)``, ``i < j``, to project (reference).

        Args:
            dt_s: step [s].
            accel_W: ``(N, 2)`` [m/s^2] summed force terms.
            human_gaps_m: ``(N, N)`` [m] surface gaps before the step.
        """
        p = self.params
        n = self.size
        act = self.active
        vel = self.velocities_W
        vel += accel_W * dt_s
        cap_speeds, min_cap = self._cap_basis()
        cap = np.maximum(cap_speeds * p.max_speed_factor, min_cap)
        speed = np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2)
        over = speed > cap
        vel[over] *= (cap[over] / speed[over])[:, None]
        vel[~act] = 0.0
        self.positions_W += vel * dt_s
        moved = float(np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2).max() * dt_s) if n else 0.0
        # Only pairs that were close before this step can overlap now (margin for
        # the robot shoving someone into a neighbour): project those alone.
        near = (human_gaps_m < 2.0 * moved + _PROJECTION_MARGIN_M) & act[:, None] & act[None, :]
        i, j = np.nonzero(np.triu(near, 1))
        return i, j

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

    def _cycle_ends(self, dt_s: float, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Remove humans past their exit end; re-enter waiting ones when there is room."""
        pos = self.positions_W
        length = self.hallway.length_m
        if self.kernels == "numba":
            gone = fast_crowd.exits(pos, self.directions, self.active, self.routed, length)
        else:
            gone = self.active & (
                ((self.directions > 0) & (pos[:, 0] > length)) | ((self.directions < 0) & (pos[:, 0] < 0.0))
            )
            if self._any_routed:
                gone &= ~self.routed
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
        waiting = np.flatnonzero(~self.active & ~self.routed)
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
