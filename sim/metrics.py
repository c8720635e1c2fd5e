"""Episode metrics: social-navigation measures from ground truth, updated every physics step.

The set follows Francis et al., "Principles and Guidelines for Evaluating
Social Robot Navigation Algorithms" (2023), plus the measures Sharma & How
("Look Before You Leap") report. Every metric is defined on the attribute or
function that computes it; docs/METRICS.md collects the definitions.

Distances between bodies are *gaps*: centre distance minus both radii, so
``gap < 0`` means the bodies overlap and ``gap = 0`` that they touch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.route import Route

#: Personal-space bubble: a gap below this is an intrusion [m].
PERSONAL_SPACE_M = 0.5
#: Bodies closer than this gap are in contact (a collision) [m].
CONTACT_GAP_M = 0.005
#: A human's robot-caused velocity deviation that counts as a path change [m/s].
PATH_CHANGE_MPS = 0.15
#: A path change re-arms once the deviation falls below this [m/s].
PATH_CHANGE_REARM_MPS = 0.075
#: Rear dodge: lateral robot speed that counts as a swerve [m/s].
DODGE_LATERAL_MPS = 0.3
#: Rear dodge: how far behind the robot a closing human may be [m].
DODGE_BEHIND_M = 3.0
#: Rear dodge: how much faster along the hallway the human must be [m/s].
DODGE_CLOSING_MPS = 0.2
#: A contact is the robot's fault when, at its first step, the robot's velocity towards the person is at least this [m/s].
AT_FAULT_MPS = 0.1
#: A contact is at rest when, at its first step, the robot's speed is below this [m/s].
AT_REST_MPS = 0.1


@dataclass
class _Events:
    """Per-slot rising-edge counter keyed by human id (a slot re-used by a new id starts fresh)."""

    inside: np.ndarray
    ids: np.ndarray
    count: int = 0

    def update(self, ids: np.ndarray, condition: np.ndarray, release: np.ndarray | None = None) -> None:
        if len(ids) != len(self.ids):
            self.inside = np.zeros(len(ids), dtype=bool)
            self.ids = ids.copy()
        fresh = ids != self.ids
        self.inside[fresh] = False
        self.ids = ids.copy()
        entering = condition & ~self.inside
        self.count += int(entering.sum())
        if release is None:
            self.inside = condition.copy()
        else:
            self.inside = (self.inside | condition) & ~release


@dataclass
class _Contacts:
    """Contacts with humans, classified at their first step (a slot re-used by a new id starts fresh).

    A contact is one continuous run of steps in contact with one human. At its
    first step it is *at fault* when the robot's velocity towards the person
    (along the centre line) is at least ``AT_FAULT_MPS``, *at rest* when the
    robot's speed is below ``AT_REST_MPS``, and *other moving* otherwise (the
    robot moving, but not towards them: a person walking into its side or back).
    """

    inside: np.ndarray
    ids: np.ndarray
    at_fault: int = 0
    at_rest: int = 0
    other_moving: int = 0

    def update(self, ids: np.ndarray, touching: np.ndarray, rel_W: np.ndarray, robot_velocity_W: np.ndarray) -> None:
        if len(ids) != len(self.ids):
            self.inside = np.zeros(len(ids), dtype=bool)
            self.ids = ids.copy()
        self.inside[ids != self.ids] = False
        self.ids = ids.copy()
        entering = touching & ~self.inside
        self.inside = touching.copy()
        if not entering.any():
            return
        rel = rel_W[entering]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        unit = rel / np.maximum(dist, 1e-12)[:, None]
        toward = unit @ np.asarray(robot_velocity_W, dtype=float)
        speed = float(np.hypot(*robot_velocity_W))
        fault = toward >= AT_FAULT_MPS
        self.at_fault += int(fault.sum())
        if speed < AT_REST_MPS:
            self.at_rest += int((~fault).sum())
        else:
            self.other_moving += int((~fault).sum())


class EpisodeMetrics:
    """Accumulates one episode's metrics; ``as_dict`` gives the flat JSON-able result."""

    def __init__(self, goal_xy_W: np.ndarray, route: Route | None = None) -> None:
        self.goal_xy_W = np.asarray(goal_xy_W, dtype=float)
        #: A bent route (three or more waypoints): "ahead" and "lateral" follow its tangent
        #: at the robot; a straight hallway keeps the x axis (and its exact arithmetic).
        self._bent_route = route if route is not None and len(route.waypoints_W) > 2 else None
        self.elapsed_s = 0.0
        self.path_length_m = 0.0
        self.turning_rad = 0.0
        self.min_gap_m = np.inf
        self.time_in_personal_space_s = 0.0
        self.collisions_wall = 0
        self.success = False
        self.time_to_goal_s: float | None = None
        self._jerk_sum = 0.0
        self._jerk_n = 0
        self._prev_xy: np.ndarray | None = None
        self._prev_theta: float | None = None
        self._prev_vel: np.ndarray | None = None
        self._prev_acc: np.ndarray | None = None
        self._wall_contact = False
        empty = np.zeros(0, dtype=bool)
        no_ids = np.zeros(0, dtype=np.int64)
        self._collisions = _Events(empty, no_ids)
        self._contacts = _Contacts(empty, no_ids)
        self._personal = _Events(empty, no_ids)
        self._path_changes = _Events(empty, no_ids)
        self._dodging = False
        self.rear_dodges = 0

    def update(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray,
        robot_theta_rad: float,
        robot_velocity_W: np.ndarray,
        robot_radius_m: float,
        human_ids: np.ndarray,
        humans_W: np.ndarray,
        human_velocities_W: np.ndarray,
        radii_m: np.ndarray,
        robot_deviation_W: np.ndarray,
        wall_contact: bool,
        gaps_before_projection_m: np.ndarray | None = None,
    ) -> None:
        """Fold in one physics step (arrays cover active humans only).

        ``gaps_before_projection_m`` (aligned with ``human_ids``) are the surface
        gaps the crowd's last step reached before its hard projection separated
        bodies (``sim.crowd.Crowd.robot_gap_before_projection_m``): a human who
        walked into the robot during that step is a contact even though the
        projection moved them out of it.
        """
        self.elapsed_s += dt_s
        if self._prev_xy is not None:
            self.path_length_m += float(np.hypot(*(robot_xy_W - self._prev_xy)))
        if self._prev_theta is not None:
            self.turning_rad += abs(float((robot_theta_rad - self._prev_theta + np.pi) % (2 * np.pi) - np.pi))
        if self._prev_vel is not None and dt_s > 0:
            acc = (robot_velocity_W - self._prev_vel) / dt_s
            if self._prev_acc is not None:
                self._jerk_sum += float(np.hypot(*(acc - self._prev_acc))) / dt_s
                self._jerk_n += 1
            self._prev_acc = acc
        self._prev_xy = robot_xy_W.copy()
        self._prev_theta = robot_theta_rad
        self._prev_vel = robot_velocity_W.copy()

        if wall_contact and not self._wall_contact:
            self.collisions_wall += 1
        self._wall_contact = wall_contact

        if len(humans_W):
            d = humans_W - robot_xy_W
            gap = np.hypot(d[:, 0], d[:, 1]) - radii_m - robot_radius_m
            touching = gap < CONTACT_GAP_M
            if gaps_before_projection_m is not None and len(gaps_before_projection_m) == len(gap):
                pushed = gaps_before_projection_m < CONTACT_GAP_M
                touching |= pushed
                if np.any(pushed):
                    gap = np.where(pushed, np.minimum(gap, np.maximum(gaps_before_projection_m, 0.0)), gap)
            self.min_gap_m = min(self.min_gap_m, float(gap.min()))
            in_ps = gap < PERSONAL_SPACE_M
            if np.any(in_ps):
                self.time_in_personal_space_s += dt_s
            self._collisions.update(human_ids, touching)
            self._contacts.update(human_ids, touching, d, robot_velocity_W)
            self._personal.update(human_ids, in_ps)
            dev = np.hypot(robot_deviation_W[:, 0], robot_deviation_W[:, 1])
            self._path_changes.update(human_ids, dev > PATH_CHANGE_MPS, release=dev < PATH_CHANGE_REARM_MPS)
            self._update_dodge(robot_velocity_W, d, human_velocities_W)
        else:
            self._collisions.update(human_ids, np.zeros(0, dtype=bool))
            self._contacts.update(human_ids, np.zeros(0, dtype=bool), np.zeros((0, 2)), robot_velocity_W)
            self._personal.update(human_ids, np.zeros(0, dtype=bool))
            self._path_changes.update(human_ids, np.zeros(0, dtype=bool))
            self._dodging = False

    def _update_dodge(self, robot_velocity_W: np.ndarray, rel_W: np.ndarray, human_velocities_W: np.ndarray) -> None:
        """Rear dodge (the paper's "rear-end panic").

        Along-hallway axis ``u`` = the sign of the goal's x relative to the
        robot's progress (the hallway runs along x). A rear dodge is counted
        each time the following condition becomes true (it must become false
        before it can count again): the robot's lateral speed ``|v_y|`` exceeds
        ``DODGE_LATERAL_MPS`` while some human is behind it (``-DODGE_BEHIND_M
        <= (p_h - p_r) . u < 0`` and laterally within 1.5 m) and closing in,
        i.e. moving along ``u`` at least ``DODGE_CLOSING_MPS`` faster than the
        robot.
        """
        if self._bent_route is not None and self._prev_xy is not None:
            self._update_dodge_along_route(self._bent_route, robot_velocity_W, rel_W, human_velocities_W)
            return
        u = 1.0 if self.goal_xy_W[0] >= (self._prev_xy[0] if self._prev_xy is not None else 0.0) else -1.0
        along = rel_W[:, 0] * u
        closing = human_velocities_W[:, 0] * u - robot_velocity_W[0] * u
        behind = (along < 0) & (along >= -DODGE_BEHIND_M) & (np.abs(rel_W[:, 1]) < 1.5) & (closing > DODGE_CLOSING_MPS)
        dodging = bool(np.any(behind)) and abs(float(robot_velocity_W[1])) > DODGE_LATERAL_MPS
        if dodging and not self._dodging:
            self.rear_dodges += 1
        self._dodging = dodging

    def _update_dodge_along_route(
        self, route: Route, robot_velocity_W: np.ndarray, rel_W: np.ndarray, human_velocities_W: np.ndarray
    ) -> None:
        """The rear-dodge rule of ``_update_dodge`` with the route's tangent at the robot as ``u``."""
        assert self._prev_xy is not None
        u = route.locate(self._prev_xy).tangent
        left = np.array([-u[1], u[0]])
        along = rel_W @ u
        lateral = rel_W @ left
        closing = human_velocities_W @ u - float(robot_velocity_W @ u)
        behind = (along < 0) & (along >= -DODGE_BEHIND_M) & (np.abs(lateral) < 1.5) & (closing > DODGE_CLOSING_MPS)
        dodging = bool(np.any(behind)) and abs(float(robot_velocity_W @ left)) > DODGE_LATERAL_MPS
        if dodging and not self._dodging:
            self.rear_dodges += 1
        self._dodging = dodging

    def mark_success(self) -> None:
        """The robot reached its goal now."""
        if not self.success:
            self.success = True
            self.time_to_goal_s = self.elapsed_s

    @property
    def collisions_human(self) -> int:
        """Contacts with humans (gap < ``CONTACT_GAP_M``), counted once per entry per human."""
        return self._collisions.count

    @property
    def at_fault_contacts(self) -> int:
        """Contacts whose first step had the robot moving towards the person at >= ``AT_FAULT_MPS`` (``_Contacts``)."""
        return self._contacts.at_fault

    @property
    def at_rest_contacts(self) -> int:
        """Contacts whose first step had the robot's speed below ``AT_REST_MPS`` (passive safety allows them)."""
        return self._contacts.at_rest

    @property
    def other_moving_contacts(self) -> int:
        """Contacts with the robot moving (speed >= ``AT_REST_MPS``) but not towards the person at ``AT_FAULT_MPS``."""
        return self._contacts.other_moving

    @property
    def moving_contacts(self) -> int:
        """Contacts with the robot not at rest (at fault or other moving): the ones that end an episode."""
        return self._contacts.at_fault + self._contacts.other_moving

    @property
    def personal_space_violations(self) -> int:
        """Entries of the robot into a human's bubble (gap < ``PERSONAL_SPACE_M``), once per entry per human."""
        return self._personal.count

    @property
    def human_path_changes(self) -> int:
        """Times a human's robot-caused velocity deviation rose above ``PATH_CHANGE_MPS``.

        The deviation is the counterfactual of ``sim.crowd``: the part of the
        human's velocity that the robot's social-force term alone produced (the
        robot's share of their steering, relaxed with the driving time
        constant). It must fall below ``PATH_CHANGE_REARM_MPS`` before the same
        human can count again.
        """
        return self._path_changes.count

    def as_dict(self) -> dict[str, float | int | bool | None]:
        """Flat JSON-able metrics.

        - ``success``: the robot reached the goal before a collision or the time limit.
        - ``time_to_goal_s``: episode time at success [s], None otherwise.
        - ``avg_speed``: path length / elapsed time [m/s].
        - ``path_length_m``: distance the robot's centre travelled [m].
        - ``collisions_human``, ``collisions_wall``: contact entries (walls and boxes for the latter).
        - ``at_fault_contacts``, ``at_rest_contacts``, ``other_moving_contacts``: the human
          contacts by the robot's motion at their first step (see ``_Contacts``); they add
          up to ``collisions_human``.
        - ``personal_space_violations``, ``time_in_personal_space_s``: bubble entries; time with
          any human's gap below 0.5 m [s].
        - ``human_path_changes``: see the property.
        - ``min_distance_m``: smallest robot-human gap [m], None without humans.
        - ``jerk``: mean magnitude of the finite-difference jerk of the robot's velocity [m/s^3].
        - ``path_irregularity``: total absolute heading change per metre travelled [rad/m].
        - ``rear_dodges``: see ``_update_dodge``.
        """
        return {
            "success": self.success,
            "time_to_goal_s": None if self.time_to_goal_s is None else round(self.time_to_goal_s, 4),
            "elapsed_s": round(self.elapsed_s, 4),
            "avg_speed": self.path_length_m / self.elapsed_s if self.elapsed_s > 0 else 0.0,
            "path_length_m": self.path_length_m,
            "collisions_human": self.collisions_human,
            "collisions_wall": self.collisions_wall,
            "at_fault_contacts": self.at_fault_contacts,
            "at_rest_contacts": self.at_rest_contacts,
            "other_moving_contacts": self.other_moving_contacts,
            "personal_space_violations": self.personal_space_violations,
            "time_in_personal_space_s": round(self.time_in_personal_space_s, 4),
            "human_path_changes": self.human_path_changes,
            "min_distance_m": None if not np.isfinite(self.min_gap_m) else self.min_gap_m,
            "jerk": self._jerk_sum / self._jerk_n if self._jerk_n else 0.0,
            "path_irregularity": self.turning_rad / self.path_length_m if self.path_length_m > 1e-9 else 0.0,
            "rear_dodges": self.rear_dodges,
        }
