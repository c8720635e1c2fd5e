"""Maneuver labels read off the chosen plan and the scene: they describe, they never decide.

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways", describe the behaviour their cost
produces as following, peeking, passing and merging. This module names what
the already-chosen plan does, for display and metrics; the planner's choice
never depends on it. Geometry is measured along the direction to the goal
(``u``) and across it (``n``):

- CRUISE: no slower human blocks the robot's lane ahead.
- FOLLOW: a slower human blocks the lane and the plan stays behind them.
- PEEK: the first primitive moves the robot sideways out of the blocking
  human's line (and the plan ends out of it) while keeping it behind them.
- PASS: the robot is beside or ahead of that human with lateral clearance, or
  its first primitive gets it there.
- MERGE: the plan moves back towards the human's line: in front of them after
  a pass, or behind them after a peek (a *failed peek*, counted once).

Memory (which human is being peeked at or passed) only keeps a label stable
across ticks; it is cleared by ``reset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import HumanTrack, Maneuver, RobotState


@dataclass(frozen=True)
class LabelGeometry:
    """Thresholds of the labeller [m, m/s].

    Attributes:
        lane_halfwidth_m: a human this close to the robot's line across ``u`` is in its lane.
        lookahead_m: how far ahead a human can block the robot.
        side_offset_m: lateral separation that counts as out of the human's line.
        slower_fraction: a human is "slower" below this fraction of the robot's top speed.
    """

    lane_halfwidth_m: float = 0.6
    lookahead_m: float = 6.0
    side_offset_m: float = 0.45
    slower_fraction: float = 0.9


@dataclass(frozen=True)
class Label:
    """A label and whether this tick ends a peek back behind the same human."""

    maneuver: Maneuver
    failed_peek: bool = False
    lead_id: int | None = None


class ManeuverLabeler:
    """Names the chosen plan; keeps which human a peek or pass is about."""

    def __init__(self, geometry: LabelGeometry | None = None) -> None:
        self.geometry = geometry or LabelGeometry()
        self._peek_id: int | None = None
        self._peek_max_sep = 0.0
        self._pass_id: int | None = None
        self._back_id: int | None = None

    def reset(self) -> None:
        self._peek_id = None
        self._peek_max_sep = 0.0
        self._pass_id = None
        self._back_id = None

    def label(
        self,
        robot: RobotState,
        goal_W: np.ndarray,
        plan_xy: np.ndarray,
        tracks: tuple[HumanTrack, ...],
        predicted_mean_W: np.ndarray,
        v_max_mps: float,
        near_steps: int = 10,
    ) -> Label:
        """Label the chosen plan.

        Args:
            robot: current robot state.
            goal_W: ``(2,)`` [m] goal.
            plan_xy: ``(T+1, 2)`` [m] chosen plan, row 0 the robot now.
            tracks: tracked humans.
            predicted_mean_W: ``(H, T, 2)`` [m] mean prediction of each track (steps 1..T).
            v_max_mps: robot top speed [m/s].
            near_steps: steps of the plan the robot commits to now (its first
                primitive): PASS means it gets beside the human within them.
        """
        geo = self.geometry
        here = robot.position_W
        to_goal = np.asarray(goal_W, dtype=float) - here
        dist = float(np.linalg.norm(to_goal))
        u = to_goal / dist if dist > 1e-6 else np.array([np.cos(robot.theta_rad), np.sin(robot.theta_rad)])
        n = np.array([-u[1], u[0]])
        ids = [t.track_id for t in tracks]

        def rel(i: int) -> tuple[float, float, float, np.ndarray]:
            """Along, across, along-speed of track i now; its mean path (T+1, 2)."""
            p = np.asarray(tracks[i].position_W, dtype=float)
            d = p - here
            path = np.vstack([p[None, :], predicted_mean_W[i]])
            return float(d @ u), float(d @ n), float(np.asarray(tracks[i].velocity_W) @ u), path

        def plan_rel(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Plan minus the human's path, along and (absolute) across ``u``."""
            steps = min(plan_xy.shape[0], path.shape[0])
            offset = plan_xy[:steps] - path[:steps]
            return offset @ u, np.abs(offset @ n)

        near_end = near_steps

        # Memory of a pass in progress: PASS while beside (or still closing in without
        # backing off), MERGE while moving back in line in front of the human.
        if self._pass_id is not None and self._pass_id in ids:
            along, across, _, path = rel(ids.index(self._pass_id))
            sep_now = abs(across)
            _, plan_sep = plan_rel(path)
            sep_near = float(plan_sep[min(near_end, plan_sep.size - 1)])
            if along > 0.6 and sep_near >= sep_now - 0.05:
                return Label(Maneuver.PASS, lead_id=self._pass_id)
            if -3.0 < along <= 0.6 and sep_now > 0.3:
                if sep_near < sep_now - 0.1 and along < -0.5:
                    return Label(Maneuver.MERGE, lead_id=self._pass_id)
                if along > -1.0:
                    return Label(Maneuver.PASS, lead_id=self._pass_id)
        self._pass_id = None

        lead = None
        best_along = np.inf
        for i, track in enumerate(tracks):
            along, across, v_along, _ = rel(i)
            remembered = track.track_id in (self._peek_id, self._back_id)
            keep = remembered and -0.5 < along <= geo.lookahead_m and abs(across) < 2.5
            blocking = (
                0.0 < along <= geo.lookahead_m
                and abs(across) < geo.lane_halfwidth_m
                and -0.3 < v_along < geo.slower_fraction * v_max_mps
            )
            if (keep or blocking) and along < best_along:
                lead, best_along = i, along
        if lead is None:
            self._peek_id = self._back_id = None
            return Label(Maneuver.CRUISE)

        lead_id = tracks[lead].track_id
        along, across, _, path = rel(lead)
        plan_along, plan_sep = plan_rel(path)
        sep_now = abs(across)
        sep_end = float(plan_sep[-1])
        near = slice(0, min(plan_sep.size, near_end + 1))
        beside = (plan_along[near] > -0.6) & (plan_sep[near] > geo.side_offset_m)
        if (sep_now > geo.side_offset_m and along < 0.6) or bool(np.any(beside)):
            self._pass_id, self._peek_id = lead_id, None
            return Label(Maneuver.PASS, lead_id=lead_id)
        peeking = self._peek_id == lead_id
        sep_near = float(plan_sep[near][-1])
        moving_out = sep_near > sep_now + 0.05 and sep_end > geo.side_offset_m
        staying_out = peeking and sep_near >= sep_now - 0.05
        if moving_out or staying_out:
            if not peeking:
                self._peek_id, self._peek_max_sep, self._back_id = lead_id, sep_now, None
            self._peek_max_sep = max(self._peek_max_sep, sep_now)
            return Label(Maneuver.PEEK, lead_id=lead_id)
        if peeking:
            # The peek ends here: a failed peek if the robot had got out of line and now comes back.
            self._peek_id = None
            if self._peek_max_sep > geo.side_offset_m * 0.5:
                self._back_id = lead_id
                return Label(Maneuver.MERGE, failed_peek=True, lead_id=lead_id)
        if self._back_id == lead_id and sep_now > geo.side_offset_m * 0.5:
            return Label(Maneuver.MERGE, lead_id=lead_id)
        self._back_id = None
        return Label(Maneuver.FOLLOW, lead_id=lead_id)
