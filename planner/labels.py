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
    """Names the chosen plan; remembers which human a peek or pass is about.

    Phases of the remembered maneuver: ``"peek"``, ``"pass"``, ``"merge"``
    (moving back in line in front of the human) and ``"back"`` (moving back in
    line behind them after a failed peek).
    """

    def __init__(self, geometry: LabelGeometry | None = None) -> None:
        self.geometry = geometry or LabelGeometry()
        self.reset()

    def reset(self) -> None:
        self._target: int | None = None
        self._phase: str | None = None
        self._max_sep = 0.0

    def _forget(self) -> None:
        self.reset()

    @property
    def memory(self) -> tuple[int | None, str | None, float]:
        """``(target track id, phase, largest lateral separation [m])`` the next label starts from.

        Read-only view for the ``distilled`` policy's features (the label depends on it).
        """
        return self._target, self._phase, self._max_sep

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

        def rel(i: int) -> tuple[float, float, float]:
            d = np.asarray(tracks[i].position_W, dtype=float) - here
            return float(d @ u), float(d @ n), float(np.asarray(tracks[i].velocity_W, dtype=float) @ u)

        # Which human is the maneuver about: the remembered one while it is near, else the
        # nearest slower human ahead in the robot's lane.
        ids = [t.track_id for t in tracks]
        target = None
        if self._target is not None and self._target in ids:
            i = ids.index(self._target)
            along, across, _ = rel(i)
            if -3.0 < along <= geo.lookahead_m and abs(across) < 2.5:
                target = i
        if target is None:
            self._forget()
            best = np.inf
            for i in range(len(tracks)):
                along, across, v_along = rel(i)
                blocking = (
                    0.0 < along <= geo.lookahead_m
                    and abs(across) < geo.lane_halfwidth_m
                    and -0.3 < v_along < geo.slower_fraction * v_max_mps
                )
                if blocking and along < best:
                    target, best = i, along
        if target is None:
            return Label(Maneuver.CRUISE)
        target_id = tracks[target].track_id
        self._target = target_id
        along, across, _ = rel(target)
        sep_now = abs(across)

        p = np.asarray(tracks[target].position_W, dtype=float)
        path = np.vstack([p[None, :], predicted_mean_W[target]])
        steps = min(plan_xy.shape[0], path.shape[0])
        offset = plan_xy[:steps] - path[:steps]
        plan_along, plan_sep = offset @ u, np.abs(offset @ n)
        near = slice(0, min(steps, near_steps + 1))
        sep_near, sep_end = float(plan_sep[near][-1]), float(plan_sep[-1])
        retreating = sep_near < sep_now - 0.1
        phase = self._phase
        self._max_sep = max(self._max_sep, sep_now) if phase in ("peek", "pass") else sep_now

        def out(maneuver: Maneuver, new_phase: str | None, failed: bool = False) -> Label:
            self._phase = new_phase
            return Label(maneuver, failed_peek=failed, lead_id=target_id)

        # Ahead of the human: merging back in line in front of them, or done.
        if along < -0.5:
            if phase in ("pass", "merge") and sep_now > 0.3 and (retreating or (phase == "merge" and sep_near < sep_now)):
                return out(Maneuver.MERGE, "merge")
            if along < -1.0 or sep_now <= 0.3:
                self._forget()
                return Label(Maneuver.CRUISE)
            return out(Maneuver.PASS, "pass")
        # Beside the human with clearance, or the committed primitive gets there.
        beside_now = sep_now > geo.side_offset_m and along < 0.6
        beside_soon = bool(np.any((plan_along[near] > -0.6) & (plan_sep[near] > geo.side_offset_m)))
        if beside_now or (beside_soon and not retreating):
            return out(Maneuver.PASS, "pass")
        # Behind the human.
        moving_out = sep_near > sep_now + 0.1 and sep_end > geo.side_offset_m
        if phase == "pass" and not retreating:
            return out(Maneuver.PASS, "pass")
        if phase == "peek" and not retreating:
            return out(Maneuver.PEEK, "peek")
        if moving_out:
            self._max_sep = sep_now
            return out(Maneuver.PEEK, "peek")
        if phase in ("peek", "pass") and self._max_sep > geo.side_offset_m:
            # Out of line and now back towards it behind the same human: a failed peek.
            return out(Maneuver.MERGE, "back", failed=True)
        if phase == "back" and sep_now > geo.side_offset_m * 0.5:
            return out(Maneuver.MERGE, "back")
        return out(Maneuver.FOLLOW, None)
