"""The ``follow`` planner: seek the goal in your lane, follow whoever is ahead, never pass.

This is the "frozen robot" reference that Sharma & How ("Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways")
argue against: stuck behind a slow walker, it slows to their pace and stays
there. It is a function of the observation (plus the lane it started in):

- lane keeping: the heading is steered towards the lane centre ``lane_y`` with
  ``theta_des = atan2(k_lane (lane_y - y), u)`` (``u = +-1``, the direction
  to the goal along the hallway);
- speed: the smallest of the top speed, a gap controller on the nearest body
  in the robot's corridor ahead (tracked human or static cell),
  ``v = v_lead + k_gap (gap - standoff - headway * v_lead)``, a braking
  envelope ``sqrt(2 a_brake (gap - standoff))`` and an approach ramp near the goal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from planner.route_frame import route_frame
from planner.state import Command, Maneuver, Observation, PlanResult, ScoredCandidate, check_numbers


@dataclass(frozen=True)
class FollowParams:
    """Tuning of the follow planner.

    Attributes:
        lookahead_m: how far ahead bodies are considered [m].
        corridor_margin_m: extra half-width of the corridor beyond both radii [m].
        standoff_m: gap kept to the body ahead when stopped [m].
        headway_s: extra gap per m/s of the leader's speed [s].
        gap_gain_per_s: gain of the gap controller [1/s].
        brake_mps2: deceleration assumed for the braking envelope [m/s^2].
        lane_gain_per_m: heading tilt per metre off the lane centre.
        heading_gain_per_s: turn rate per radian of heading error [1/s].
        omega_max_radps: turn-rate command limit [rad/s].
        goal_ramp_per_s: speed per metre of distance left to the goal [1/s].
        horizon_s: length of the displayed rollout [s].
    """

    lookahead_m: float = 10.0
    corridor_margin_m: float = 0.15
    standoff_m: float = 0.8
    headway_s: float = 1.0
    gap_gain_per_s: float = 0.8
    brake_mps2: float = 1.0
    lane_gain_per_m: float = 1.0
    heading_gain_per_s: float = 2.0
    omega_max_radps: float = 2.0
    goal_ramp_per_s: float = 1.5
    horizon_s: float = 2.0

    def __post_init__(self) -> None:
        check_numbers(self, zero_ok=True)


class FollowPlanner:
    """Goal-seeking lane follower that never passes.

    Args:
        **overrides: any ``FollowParams`` field.

    Raises:
        ValueError: unknown or invalid parameter.
    """

    name = "follow"

    def __init__(self, **overrides: Any) -> None:
        known = {f.name for f in fields(FollowParams)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"unknown follow parameter(s) {unknown}; valid: {sorted(known)}")
        self.params = replace(FollowParams(), **overrides)
        self._lane_y: float | None = None

    def reset(self) -> None:
        """Forget the lane of the previous episode."""
        self._lane_y = None

    def plan(self, obs: Observation) -> PlanResult:
        """One tick; never raises (failures become ``PlanResult.stopped``)."""
        start = time.perf_counter()
        try:
            result = self._plan(obs)
        except Exception as exc:  # noqa: BLE001 - a planner must not raise into the loop
            return PlanResult.stopped(f"follow planner failed: {exc}")
        return replace(result, compute_ms=(time.perf_counter() - start) * 1e3)

    def _plan(self, obs: Observation) -> PlanResult:
        p = self.params
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        s = obs.robot
        if self._lane_y is None:
            self._lane_y = s.y_m
        to_goal = obs.goal_W - s.position_W
        if obs.route_W is not None:
            return self._plan_on_route(obs, obs.route_W)
        u = 1.0 if to_goal[0] >= 0 else -1.0
        dist_goal = float(np.hypot(*to_goal))
        if dist_goal < 0.1:
            return PlanResult(command=Command.stop(), maneuver=Maneuver.STOP, reason="at goal")

        gap, lead_speed = self._nearest_ahead(obs, u)
        v, following = self._follow_speed(obs.v_max_mps, gap, lead_speed)
        v = min(v, max(0.3, p.goal_ramp_per_s * abs(float(to_goal[0]))))

        heading_des = float(np.arctan2(p.lane_gain_per_m * (self._lane_y - s.y_m), u))
        err = float((heading_des - s.theta_rad + np.pi) % (2 * np.pi) - np.pi)
        omega = float(np.clip(p.heading_gain_per_s * err, -p.omega_max_radps, p.omega_max_radps))
        return self._result(obs, Command(float(v), omega), following, gap, lead_speed)

    def _plan_on_route(self, obs: Observation, route_W: np.ndarray) -> PlanResult:
        """The same law in the frame of the route segment the robot is on (a bent route)."""
        p = self.params
        s = obs.robot
        frame = route_frame(route_W, s.position_W)
        if frame.remaining_m < 0.1:
            return PlanResult(command=Command.stop(), maneuver=Maneuver.STOP, reason="at goal")
        gap, lead_speed = self._nearest_ahead(obs, 1.0, frame.tangent)
        v, following = self._follow_speed(obs.v_max_mps, gap, lead_speed)
        v = min(v, max(0.3, p.goal_ramp_per_s * frame.remaining_m))
        # The lane is the route itself (the route starts at the robot).
        along_heading = float(np.arctan2(frame.tangent[1], frame.tangent[0]))
        heading_des = along_heading + float(np.arctan2(-p.lane_gain_per_m * frame.lateral_m, 1.0))
        err = float((heading_des - s.theta_rad + np.pi) % (2 * np.pi) - np.pi)
        omega = float(np.clip(p.heading_gain_per_s * err, -p.omega_max_radps, p.omega_max_radps))
        if abs(err) > 0.6:
            v = min(v, 0.5)
        return self._result(obs, Command(float(v), omega), following, gap, lead_speed)

    def _follow_speed(self, v_max: float, gap: float | None, lead_speed: float) -> tuple[float, bool]:
        """The speed that keeps the standoff and headway behind the lead (and whether it binds)."""
        p = self.params
        if gap is None:
            return v_max, False
        lead = max(lead_speed, 0.0)
        v_gap = lead + p.gap_gain_per_s * (gap - p.standoff_m - p.headway_s * lead)
        v_brake = float(np.sqrt(2.0 * p.brake_mps2 * max(gap - p.standoff_m, 0.0))) + lead
        v_follow = max(0.0, min(v_gap, v_brake))
        if v_follow < v_max:
            return v_follow, True
        return v_max, False

    def _result(
        self, obs: Observation, command: Command, following: bool, gap: float | None, lead_speed: float
    ) -> PlanResult:
        """The plan for ``command``, labelled FOLLOW / CRUISE / STOP, with the gap as its terms."""
        s = obs.robot
        label = Maneuver.FOLLOW if following else Maneuver.CRUISE
        if following and command.v_mps < 1e-3:
            label = Maneuver.STOP
        chosen = ScoredCandidate(
            states=self._rollout(s.x_m, s.y_m, s.theta_rad, command),
            terms={"gap_m": float(gap) if gap is not None else float("inf"), "lead_speed_mps": float(lead_speed)},
            total=0.0,
        )
        return PlanResult(command=command, maneuver=label, chosen=chosen, candidates=(chosen,))

    def _nearest_ahead(self, obs: Observation, u: float, axis: np.ndarray | None = None) -> tuple[float | None, float]:
        """Gap [m] to the nearest body in the corridor ahead and its speed along ``u`` [m/s]."""
        p = self.params
        s = obs.robot
        best: float | None = None
        speed = 0.0
        ax = np.array([u, 0.0]) if axis is None else axis
        for tr in obs.tracks:
            if axis is None:
                along = float((tr.position_W[0] - s.x_m) * u)
                lateral = abs(float(tr.position_W[1] - s.y_m))
            else:
                d = np.asarray(tr.position_W, dtype=float) - s.position_W
                along = float(d @ ax)
                lateral = abs(float(d[0] * ax[1] - d[1] * ax[0]))
            if along <= 0 or along > p.lookahead_m:
                continue
            if lateral > obs.robot_radius_m + tr.radius_m + p.corridor_margin_m:
                continue
            gap = along - obs.robot_radius_m - tr.radius_m
            if best is None or gap < best:
                best, speed = gap, float(tr.velocity_W[0] * u) if axis is None else float(tr.velocity_W @ ax)
        # Along (u, 0) this gives the same cells as a straight corridor (the offsets' order aside).
        static_gap = self._static_gap_along(obs, ax)
        if static_gap is not None and (best is None or static_gap < best):
            best, speed = static_gap, 0.0
        return best, speed

    def _static_gap_along(self, obs: Observation, axis: np.ndarray) -> float | None:
        """Gap [m] to the first occupied static cell in the corridor along ``axis``, or None."""
        p = self.params
        s = obs.robot
        step = obs.grid.resolution_m
        along = np.arange(step, p.lookahead_m, step)
        r = 0.9 * obs.robot_radius_m
        offsets = np.linspace(-r, r, 5)
        normal = np.array([-axis[1], axis[0]])
        pts = s.position_W[None, None, :] + along[:, None, None] * axis + offsets[None, :, None] * normal
        inside = obs.grid.contains(pts)
        row, col = obs.grid.world_to_cell(pts)
        occ = np.zeros(pts.shape[:2], dtype=bool)
        occ[inside] = obs.static_occupied[row[inside], col[inside]]
        hit = np.flatnonzero(occ.any(axis=1))
        if len(hit) == 0:
            return None
        return float(along[hit[0]] - obs.robot_radius_m)

    def _rollout(self, x: float, y: float, theta: float, command: Command) -> np.ndarray:
        """Constant-twist rollout ``(T+1, 5)`` for display."""
        dt = 0.1
        n = max(1, int(round(self.params.horizon_s / dt)))
        states = np.zeros((n + 1, 5))
        states[0] = (x, y, theta, command.v_mps, command.omega_radps)
        for k in range(n):
            x += command.v_mps * np.cos(theta) * dt
            y += command.v_mps * np.sin(theta) * dt
            theta += command.omega_radps * dt
            states[k + 1] = (x, y, theta, command.v_mps, command.omega_radps)
        return states
