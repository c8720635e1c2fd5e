"""HATEB: the human-aware timed elastic band (CoHAN) as a peekpass baseline.

Singamaneni, P. T., Favier, A. and Alami, R. (2021), "Human-aware navigation
planner for diverse human-robot interaction contexts", IEEE/RSJ IROS (CoHAN).
The timed elastic band itself is Rösmann et al. 2012/2017 ("Trajectory
modification considering dynamic constraints of autonomous robots"; "Integrated
online trajectory planning and optimization in distinctive topologies").

The band is a sequence of robot poses ``s_k = (x_k, y_k, theta_k)``,
``k = 0..N``, and the time intervals ``dT_k`` between them. Pose 0 is the
robot now; poses 1..N and every interval are optimised jointly as a sparse
nonlinear least-squares problem (``scipy.optimize.least_squares``, trust-region
reflective, with a batched finite-difference Jacobian), warm-started each tick from the
previous band shifted by the elapsed time. Its terms (see ``band_terms.py``)
are the TEB ones (non-holonomic kinematics, forward driving, speed, turn-rate
and acceleration limits, time optimality, obstacle clearance, reaching a
local goal) plus CoHAN's human-aware ones: a safety distance to each human's
predicted position at the pose's time, a time-to-collision penalty, and a
directional penalty on driving at a human who is walking toward the robot.
The command is the band's first segment's velocity and turn rate.

Departures from the paper, and why:

- Humans' future motion is a constant-velocity prediction of the track, fixed
  during a solve (CoHAN can also optimise each human's own elastic band
  jointly with the robot's). The joint human band would need each human's
  goal, which peekpass's tracks do not carry.
- The time at which a human term looks up the human is the pose's time in the
  warm start, fixed during the solve, as in teb_local_planner's dynamic
  obstacle edges; it keeps each term local to one or two poses.
- Costs are hinge penalties solved by scipy's trust-region least squares
  rather than g2o's Levenberg-Marquardt; the structure of the problem is the
  same.
- One band is optimised per tick, plus, when its human-aware cost is high,
  a band started on the other side of the nearest human in the robot's way
  and one that falls in behind the nearest walker going the robot's way (a
  small version of the distinctive-topology search, and of CoHAN's choice
  between passing and yielding), keeping the cheapest.
- The band's end is pulled to a receding local goal on the straight route
  from where the mission started to its goal (``common.RouteLine``) rather
  than fixed to a global plan's via-point; the hallway needs no global
  planner.
- CoHAN's modes (single band, dual band, velocity obstacle, backoff) are
  reduced to its default dual-band-free mode.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from planner.baselines.band_terms import BandProblem, BandWeights
from planner.baselines.common import (
    RouteLine,
    UnicycleLimits,
    WallField,
    WallFieldCache,
    label_maneuver,
    limit_twist,
    nearest_tracks,
    timed_plan,
    wrap_angle,
)
from planner.state import HumanTrack, Observation, PlanResult, ScoredCandidate, check_numbers


@dataclass(frozen=True)
class HatebParams:
    """Band and solver parameters (SI units).

    Attributes:
        poses: free poses N in the band.
        lookahead_m: distance of the receding local goal [m].
        max_humans: humans (nearest first) the band considers.
        omega_max_radps: top turn rate [rad/s].
        accel_mps2: top acceleration [m/s^2].
        dt_s: control period [s].
        dt_min_s: smallest time interval between poses [s].
        dt_max_s: largest time interval between poses [s].
        max_nfev: budget of residual evaluations per solve.
        alt_band: also optimise a band started on the other side of a blocking human.
        alt_band_cost: ...when the first band's human-aware cost exceeds this.
        follow_gap_m: gap between bodies of the candidate band that follows a walker [m].
        alt_max_nfev: budget of residual evaluations for each alternative band.
        weights: weights of the band's terms.
    """

    poses: int = 10
    lookahead_m: float = 7.0
    max_humans: int = 4
    omega_max_radps: float = 2.0
    accel_mps2: float = 2.0
    dt_s: float = 0.1
    dt_min_s: float = 0.03
    dt_max_s: float = 1.5
    max_nfev: int = 8
    alt_band: bool = True
    alt_band_cost: float = 0.5
    follow_gap_m: float = 1.0
    alt_max_nfev: int = 8
    weights: BandWeights = BandWeights()

    def __post_init__(self) -> None:
        check_numbers(self)
        if self.dt_min_s >= self.dt_max_s:
            raise ValueError("dt_min_s must be below dt_max_s")


@dataclass
class _Band:
    """A band: poses ``(N+1, 3)`` rows ``(x, y, theta)`` and intervals ``(N,)`` [s]."""

    poses: np.ndarray
    dts: np.ndarray
    time_s: float
    goal_W: np.ndarray


class HatebPlanner:
    """Human-aware timed elastic band (Singamaneni et al. 2021)."""

    name = "hateb"

    def __init__(self, **overrides: Any) -> None:
        self.params = replace(HatebParams(), **overrides)
        self._walls = WallFieldCache()
        self._band: _Band | None = None
        self._route = RouteLine()

    def reset(self) -> None:
        """Forget the warm start and the route."""
        self._band = None
        self._route.reset()

    def plan(self, obs: Observation) -> PlanResult:
        result = timed_plan("hateb", self._plan, obs)
        if result.reason.startswith("hateb failed"):
            self._band = None  # do not warm-start from a band that broke the solver
        return result

    # --- initial bands --------------------------------------------------------------

    def _straight(self, obs: Observation, goal: np.ndarray, via: np.ndarray | None = None) -> _Band:
        n = self.params.poses
        start = obs.robot.position_W
        if via is None:
            points = start + np.linspace(0.0, 1.0, n + 1)[:, None] * (goal - start)
        else:
            split = n // 2
            first = start + np.linspace(0.0, 1.0, split + 1)[:, None] * (via - start)
            second = via + np.linspace(0.0, 1.0, n - split + 1)[1:, None] * (goal - via)
            points = np.vstack([first, second])
        return self._band_through(obs, points, max(obs.v_max_mps * 0.8, 0.3), goal)

    def _shifted(self, obs: Observation, goal: np.ndarray) -> _Band | None:
        """The previous band from now on, stretched to the new local goal, or None when stale.

        The remaining part of the last band (from the elapsed time on) plus a
        last leg to the moved local goal is resampled to N equal-length
        segments; intervals keep the last band's mean speed.
        """
        band = self._band
        if band is None:
            return None
        elapsed = obs.time_s - band.time_s
        if not 0.0 <= elapsed < 1.0 or float(np.linalg.norm(goal - band.goal_W)) > 2.0:
            return None
        times = np.concatenate([[0.0], np.cumsum(band.dts)])
        if elapsed >= times[-1] - 1e-3:
            return None
        keep = times > elapsed
        now_xy = np.array([np.interp(elapsed, times, band.poses[:, i]) for i in range(2)])
        if float(np.linalg.norm(now_xy - obs.robot.position_W)) > 0.6:
            return None
        path = np.vstack([obs.robot.position_W, band.poses[keep, :2], goal])
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        if arc[-1] < 1e-3:
            return None
        samples = np.linspace(0.0, arc[-1], self.params.poses + 1)
        points = np.column_stack([np.interp(samples, arc, path[:, i]) for i in range(2)])
        lengths = np.linalg.norm(np.diff(band.poses[:, :2], axis=0), axis=1)
        speed = max(float(np.sum(lengths) / np.sum(band.dts)), 0.3)
        return self._band_through(obs, points, speed, goal)

    def _band_through(
        self, obs: Observation, points: np.ndarray, speed_mps: float, goal: np.ndarray
    ) -> _Band:
        """A band through ``points (N+1, 2)`` [m] headed along its segments, at ``speed_mps``."""
        seg = np.diff(points, axis=0)
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        rel_heading = np.unwrap(np.concatenate([[0.0], wrap_angle(heading - obs.robot.theta_rad)]))
        theta = obs.robot.theta_rad + rel_heading
        dts = np.clip(
            np.linalg.norm(seg, axis=1) / speed_mps, self.params.dt_min_s, self.params.dt_max_s
        )
        return _Band(np.column_stack([points, theta]), dts, obs.time_s, goal.copy())

    def _alternative_via(
        self, obs: Observation, goal: np.ndarray, band: _Band
    ) -> np.ndarray | None:
        """A via point beside the nearest human in the way, on the side ``band`` does not take.

        The human is taken where they will be when the robot gets to them
        (constant velocity, closing at least at 0.5 m/s, within the band's
        horizon); the side is the one the band does not use, or, when the band
        runs through the human, the one with more room to the walls.
        """
        robot = obs.robot.position_W
        frame = _goal_frame(robot, goal)
        if frame is None:
            return None
        dist, forward, left = frame
        v_fwd = max(obs.robot.v_mps, 1.0)
        horizon = float(np.sum(band.dts))
        best: tuple[float, np.ndarray] | None = None
        for track in obs.tracks:
            rel = track.position_W - robot
            along, across = float(rel @ forward), float(rel @ left)
            if not (0.0 < along < dist + 2.0 and abs(across) < 1.2):
                continue
            closing = max(v_fwd - float(track.velocity_W @ forward), 0.5)
            t_meet = min(along / closing, horizon)
            meet = track.position_W + track.velocity_W * t_meet
            if best is None or along < best[0]:
                best = (along, meet)
        if best is None:
            return None
        _, meet = best
        offset = obs.robot_radius_m + 0.25 + 0.6
        walls = self._walls.get(obs)
        sides = np.array([meet + left * offset, meet - left * offset])
        room = walls.distance(sides)
        band_across = float((band.poses[:, :2] - meet) @ left @ np.ones(len(band.poses))) / len(band.poses)
        if abs(band_across) > 0.3:
            order = [1, 0] if band_across > 0 else [0, 1]
        else:
            order = [0, 1] if room[0] >= room[1] else [1, 0]
        for i in order:
            if room[i] > obs.robot_radius_m + 0.1:
                return np.asarray(sides[i])
        return None

    def _follow_band(self, obs: Observation, goal: np.ndarray, band: _Band) -> _Band | None:
        """A band that ends a following gap behind the nearest human ahead walking the robot's way."""
        robot = obs.robot.position_W
        frame = _goal_frame(robot, goal)
        if frame is None:
            return None
        dist, forward, left = frame
        lead: HumanTrack | None = None
        for track in obs.tracks:
            rel = track.position_W - robot
            along, across = float(rel @ forward), float(rel @ left)
            same_way = float(track.velocity_W @ forward) > 0.1
            if same_way and 0.0 < along < dist + 2.0 and abs(across) < 1.2:
                if lead is None or along < float((lead.position_W - robot) @ forward):
                    lead = track
        if lead is None:
            return None
        horizon = max(float(np.sum(band.dts)), 1.0)
        gap = obs.robot_radius_m + lead.radius_m + self.params.follow_gap_m
        end = lead.position_W + lead.velocity_W * horizon - forward * gap
        if float((end - robot) @ forward) < 0.2:
            return None
        points = robot + np.linspace(0.0, 1.0, self.params.poses + 1)[:, None] * (end - robot)
        speed = max(float(np.linalg.norm(end - robot)) / horizon, 0.1)
        return self._band_through(obs, points, speed, goal)

    # --- solve ----------------------------------------------------------------------

    def _solve(
        self,
        obs: Observation,
        goal: np.ndarray,
        humans: tuple[HumanTrack, ...],
        walls: WallField,
        limits: UnicycleLimits,
        band: _Band,
        max_nfev: int | None = None,
    ) -> tuple[float, _Band, BandProblem]:
        """Optimise ``band``; returns its cost, the optimised band and its problem."""
        p = self.params
        problem = BandProblem(
            robot=obs.robot,
            goal_W=goal,
            humans=humans,
            walls=walls,
            limits=limits,
            robot_radius_m=obs.robot_radius_m,
            pose_times_s=np.concatenate([[0.0], np.cumsum(band.dts)]),
            weights=p.weights,
        )
        z0 = problem.pack(band.poses, band.dts)
        lower, upper = problem.bounds(p.dt_min_s, p.dt_max_s)
        z0 = np.clip(z0, lower + 1e-9, upper - 1e-9)
        sol = least_squares(
            problem.residuals,
            z0,
            jac=problem.jacobian,
            bounds=(lower, upper),
            method="trf",
            max_nfev=p.max_nfev if max_nfev is None else max_nfev,
            x_scale="jac",
        )
        poses, dts = problem.unpack(sol.x)
        return float(2.0 * sol.cost), _Band(poses, dts, band.time_s, band.goal_W), problem

    @staticmethod
    def _human_cost(problem: BandProblem, band: _Band) -> float:
        """Cost of the human-aware terms of ``band``."""
        terms = problem.term_costs(problem.pack(band.poses, band.dts))
        return terms["safety"] + terms["ttc"] + terms["direction"]

    def _plan(self, obs: Observation) -> PlanResult:
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        p = self.params
        goal_far = np.asarray(obs.goal_W, dtype=float)
        if float(np.linalg.norm(goal_far - obs.robot.position_W)) < 0.15:
            self._band = None
            return PlanResult.stopped("at goal")
        limits = UnicycleLimits(obs.v_max_mps, p.omega_max_radps, p.accel_mps2, p.dt_s)
        goal = self._route.carrot(obs, p.lookahead_m)
        humans = nearest_tracks(obs, p.max_humans)
        walls = self._walls.get(obs)
        warm = self._shifted(obs, goal)
        first = warm if warm is not None else self._straight(obs, goal)
        solved = [self._solve(obs, goal, humans, walls, limits, first)]
        if p.alt_band and self._human_cost(solved[0][2], solved[0][1]) > p.alt_band_cost:
            via = self._alternative_via(obs, goal, solved[0][1])
            if via is not None:
                solved.append(
                    self._solve(obs, goal, humans, walls, limits, self._straight(obs, goal, via), p.alt_max_nfev)
                )
            behind = self._follow_band(obs, goal, solved[0][1])
            if behind is not None:
                solved.append(self._solve(obs, goal, humans, walls, limits, behind, p.alt_max_nfev))
        solved.sort(key=lambda item: item[0])
        cost, best, problem = solved[0]
        self._band = best
        v, omega = problem.first_twist(best.poses, best.dts)
        # TEB ends its band at rest on the goal; the band alone does not start braking in
        # time (it bent into a side wall 2 m before the goal at 3 m/s), so the speed is
        # held to what can stop at the goal braking at half the acceleration limit.
        v = min(v, float(np.sqrt(p.accel_mps2 * np.linalg.norm(goal_far - obs.robot.position_W))))
        command = limit_twist(obs.robot, v, omega, limits)
        candidates = []
        for c, band, prob in solved:
            states = prob.states(band.poses, band.dts)
            terms = prob.term_costs(prob.pack(band.poses, band.dts))
            candidates.append(ScoredCandidate(states=states, terms=terms, total=c))
        horizon = float(np.sum(best.dts))
        maneuver = label_maneuver(obs, candidates[0].states, horizon_s=horizon)
        return PlanResult(
            command=command,
            maneuver=maneuver,
            chosen=candidates[0],
            candidates=tuple(candidates),
            extras={"band_time_s": horizon, "band_cost": cost, "bands": float(len(solved))},
        )


def _goal_frame(
    robot_W: np.ndarray, goal_W: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """Distance to the goal and the unit ``forward`` (towards it) and ``left`` axes; None at the goal."""
    to_goal = goal_W - robot_W
    dist = float(np.linalg.norm(to_goal))
    if dist < 1e-6:
        return None
    forward = to_goal / dist
    return dist, forward, np.array([-forward[1], forward[0]])

