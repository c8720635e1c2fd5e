"""PSMM: the proactive social motion model as a peekpass baseline.

Truong, X.-T. and Ngo, T. D. (2017), "Toward socially aware robot navigation in
dynamic and crowded environments: a proactive social motion model", IEEE
Transactions on Automation Science and Engineering 14(4).

The robot is driven by an extended social force (Helbing & Molnár 1995): an
attraction that relaxes its velocity toward the preferred velocity to the
goal, plus repulsions from each human, each human group and the walls. The
*proactive* part of PSMM is that human forces are computed not only from where
a human is but from where they will be: the human's motion is predicted
(constant velocity over a short horizon) and the robot reacts to the
predicted relative position at the time of closest approach, weighted higher
the sooner that approach is. Human forces are anisotropic (humans ahead of
the robot matter more than those behind) and respect the human's personal
space, which is stretched in front of a walking human so the robot does not
cut across their path. Humans walking close together with similar velocity
form a group whose shared interaction space (centre and spread) also repels
the robot, so it does not split groups.

Departures from the paper, and why:

- Human motion is predicted by constant velocity from the tracked velocity
  (the paper uses a dedicated human-motion predictor); peekpass gives the
  baselines the same tracks as every planner and no privileged predictor.
- The paper's human states include body pose and field of view estimated
  from a camera; here a human's heading is the direction of their tracked
  velocity.
- A tangential bias around a human ahead picks a passing side that stays
  clear of the walls and of the other humans' predicted positions (none:
  no bias, the robot follows), so a robot exactly behind a human does not sit
  in the force's saddle point and does not squeeze between a human and a wall
  or an oncoming walker; the paper's open-space experiments do not need it.
- The velocity the force yields is scaled down when it puts the robot on a
  collision course sooner than ``ttc_brake_s`` (time to collision under
  constant velocity, as in the power-law model of Karamouzas, Skinner and Guy
  2014): a social force acting across a head-on encounter does not brake, and
  at 3 m/s the robot needs to.
- The resulting force is integrated over one control period and turned into
  a unicycle twist (heading-tracking), since the paper's robot is driven
  through the same kind of velocity interface; speed, turn-rate and
  acceleration limits are applied there.
- Walls come from the known static map's distance field rather than from
  laser-segmented obstacles.
- The goal attraction points at a carrot on the straight route from where the
  mission started to its goal (``common.RouteLine``), standing in for the
  paper's global path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner.baselines.common import (
    RouteLine,
    UnicycleLimits,
    WallFieldCache,
    label_maneuver,
    rollout_twist,
    time_to_collision,
    timed_plan,
    track_velocity,
)
from planner.state import HumanTrack, Observation, PlanResult, ScoredCandidate, check_numbers


@dataclass(frozen=True)
class PsmmParams:
    """Force-model parameters (SI units).

    Attributes:
        relax_time_s: relaxation time of the goal attraction [s].
        v_pref_frac: preferred speed as a fraction of the profile's v_max.
        lookahead_m: distance of the receding local goal [m].
        human_strength_mps2: repulsion strength of a human [m/s^2].
        human_range_m: repulsion range of a human [m].
        personal_space_m: personal-space radius added to the bodies [m].
        front_stretch: extra personal space in front of a walking human, as a fraction.
        anisotropy: weight of humans directly behind the robot (1 = isotropic).
        predict_horizon_s: horizon of the proactive closest-approach prediction [s].
        proactive_gain: weight of the predicted-approach force relative to the present one.
        pass_bias: tangential share of a human-ahead repulsion that picks a passing side.
        wall_strength_mps2: repulsion strength of walls [m/s^2].
        wall_range_m: repulsion range of walls [m].
        wall_lookahead_s: walls also repel from where the robot will be this soon [s].
        pass_window_s: how long a passing side must stay clear of other humans [s].
        ttc_brake_s: speed is scaled down by ``ttc / ttc_brake_s`` below this time to collision [s].
        ttc_padding_m: padding of the bodies in that time to collision [m].
        group_distance_m: humans closer than this and moving alike form a group [m].
        group_speed_tol_mps: largest velocity difference within a group [m/s].
        group_strength_mps2: repulsion strength of a group's interaction space [m/s^2].
        omega_max_radps: top turn rate [rad/s].
        accel_mps2: top acceleration [m/s^2].
        dt_s: control period [s].
        horizon_steps: steps of the displayed rollout.
    """

    relax_time_s: float = 0.5
    v_pref_frac: float = 1.0
    lookahead_m: float = 3.0
    human_strength_mps2: float = 5.0
    human_range_m: float = 0.3
    personal_space_m: float = 0.45
    front_stretch: float = 0.8
    anisotropy: float = 0.3
    predict_horizon_s: float = 2.5
    proactive_gain: float = 1.0
    pass_bias: float = 0.2
    wall_strength_mps2: float = 20.0
    wall_range_m: float = 0.2
    wall_lookahead_s: float = 0.4
    pass_window_s: float = 2.0
    ttc_brake_s: float = 1.5
    ttc_padding_m: float = 0.15
    group_distance_m: float = 1.2
    group_speed_tol_mps: float = 0.4
    group_strength_mps2: float = 4.0
    omega_max_radps: float = 2.0
    accel_mps2: float = 2.0
    dt_s: float = 0.1
    horizon_steps: int = 15

    def __post_init__(self) -> None:
        check_numbers(self, zero_ok={"front_stretch", "proactive_gain", "pass_bias"}, fractions={"anisotropy"})


class PsmmPlanner:
    """Proactive social-force robot controller (Truong & Ngo 2017)."""

    name = "psmm"

    def __init__(self, **overrides: Any) -> None:
        self.params = replace(PsmmParams(), **overrides)
        self._walls = WallFieldCache()
        self._route = RouteLine()

    def reset(self) -> None:
        """Forget the route (PSMM is otherwise memoryless)."""
        self._route.reset()

    def plan(self, obs: Observation) -> PlanResult:
        return timed_plan("psmm", self._plan, obs)

    # --- forces -----------------------------------------------------------------

    def _goal_force(self, obs: Observation, v_r: np.ndarray) -> np.ndarray:
        p = self.params
        robot = obs.robot.position_W
        target = self._route.carrot(obs, p.lookahead_m)
        delta = target - robot
        dist_goal = float(np.linalg.norm(np.asarray(obs.goal_W) - robot))
        norm = float(np.linalg.norm(delta))
        if norm < 1e-6:
            return np.asarray(-v_r / p.relax_time_s)
        speed = p.v_pref_frac * obs.v_max_mps * min(1.0, dist_goal / 1.0)
        v_des = delta / norm * speed
        return np.asarray((v_des - v_r) / p.relax_time_s)

    def _repulsion(
        self,
        rel_W: np.ndarray,
        radius_m: float,
        walk_dir: np.ndarray | None,
        heading: np.ndarray,
        strength: float,
    ) -> np.ndarray:
        """Anisotropic exponential repulsion from a body at ``-rel_W`` relative to the robot.

        Args:
            rel_W: robot position minus body position ``(2,)`` [m].
            radius_m: body radius plus robot radius [m].
            walk_dir: unit walking direction of the body, or None when standing.
            heading: unit direction the robot moves in (or wants to).
            strength: force scale [m/s^2].
        """
        p = self.params
        dist = float(np.linalg.norm(rel_W))
        n = rel_W / dist if dist > 1e-6 else -heading
        space = p.personal_space_m
        if walk_dir is not None:
            space *= 1.0 + p.front_stretch * max(float(walk_dir @ n), 0.0)
        gap = dist - radius_m - space
        cos_phi = float(heading @ -n)  # 1 when the body is straight ahead
        weight = p.anisotropy + (1.0 - p.anisotropy) * (1.0 + cos_phi) / 2.0
        return np.asarray(strength * weight * math.exp(min(-gap / p.human_range_m, 30.0)) * n)

    def _human_forces(
        self, obs: Observation, v_r: np.ndarray, heading: np.ndarray, tracks: tuple[HumanTrack, ...]
    ) -> np.ndarray:
        p = self.params
        robot = obs.robot.position_W
        left = np.array([-heading[1], heading[0]])
        total = np.zeros(2)
        for track in tracks:
            rel = robot - track.position_W
            speed_h = float(np.linalg.norm(track.velocity_W))
            walk = track.velocity_W / speed_h if speed_h > 0.1 else None
            radius = obs.robot_radius_m + track.radius_m
            force = self._repulsion(rel, radius, walk, heading, p.human_strength_mps2)
            # proactive: the relative position at the predicted closest approach
            v_rel = v_r - track.velocity_W
            vv = float(v_rel @ v_rel)
            t_star = 0.0 if vv < 1e-9 else float(np.clip(-(rel @ v_rel) / vv, 0.0, p.predict_horizon_s))
            if t_star > 0.0:
                rel_star = rel + v_rel * t_star
                if float(np.linalg.norm(rel_star)) < 1e-3:
                    rel_star = rel / max(float(np.linalg.norm(rel)), 1e-6) * 1e-3
                urgency = 1.0 - t_star / p.predict_horizon_s
                force = force + p.proactive_gain * urgency * self._repulsion(
                    rel_star, radius, walk, heading, p.human_strength_mps2
                )
            # pick a passing side around a human ahead: the one with more room
            ahead = float(heading @ -rel)
            if ahead > 0.0:
                total += p.pass_bias * float(np.linalg.norm(force)) * self._free_side(obs, track, left, tracks)
            total += force
        return total

    def _free_side(
        self, obs: Observation, track: HumanTrack, left: np.ndarray, tracks: tuple[HumanTrack, ...]
    ) -> np.ndarray:
        """Lateral direction (``left``, ``-left`` or zero) in which to pass ``track``.

        A side is open when a robot beside the human stays clear of the walls
        and of every other human's predicted position over the next
        ``pass_window_s`` (constant velocity); of the open sides the roomier
        wins, and with none open the robot gets no passing bias (it follows).
        """
        p = self.params
        walls = self._walls.get(obs)
        reach = track.radius_m + obs.robot_radius_m + 0.3
        times = np.linspace(0.0, p.pass_window_s, 5)
        others = [o for o in tracks if o is not track]
        if others:
            pos = np.stack([o.position_W for o in others])  # (M, 2)
            vel = np.stack([o.velocity_W for o in others])
            radii = np.array([o.radius_m for o in others])
            at = pos[:, None, :] + times[None, :, None] * vel[:, None, :]  # (M, 5, 2)
        room = np.empty(2)
        for i, side in enumerate((left, -left)):
            beside = track.position_W + reach * side + times[:, None] * track.velocity_W  # (5, 2)
            clearance = float(np.min(walls.distance(beside)))
            if others:
                gaps = np.linalg.norm(beside[None] - at, axis=-1) - radii[:, None]
                clearance = min(clearance, float(np.min(gaps)))
            room[i] = clearance
        best = int(np.argmax(room))
        if room[best] < obs.robot_radius_m + 0.1:
            return np.zeros(2)
        return np.asarray(left if best == 0 else -left)

    def _group_forces(
        self, obs: Observation, heading: np.ndarray, tracks: tuple[HumanTrack, ...]
    ) -> np.ndarray:
        p = self.params
        robot = obs.robot.position_W
        total = np.zeros(2)
        for i, a in enumerate(tracks):
            for b in tracks[i + 1 :]:
                gap = float(np.linalg.norm(a.position_W - b.position_W))
                alike = float(np.linalg.norm(a.velocity_W - b.velocity_W)) < p.group_speed_tol_mps
                if gap < p.group_distance_m and alike:
                    centre = 0.5 * (a.position_W + b.position_W)
                    velocity = 0.5 * (a.velocity_W + b.velocity_W)
                    speed = float(np.linalg.norm(velocity))
                    walk = velocity / speed if speed > 0.1 else None
                    radius = obs.robot_radius_m + 0.5 * gap + max(a.radius_m, b.radius_m)
                    total += self._repulsion(
                        robot - centre, radius, walk, heading, p.group_strength_mps2
                    )
        return total

    def _wall_force(self, obs: Observation, v_r: np.ndarray) -> np.ndarray:
        p = self.params
        walls = self._walls.get(obs)
        points = obs.robot.position_W[None, :] + np.outer([0.0, p.wall_lookahead_s], v_r)
        gaps = walls.distance(points) - obs.robot_radius_m
        worst = int(np.argmin(gaps))
        clearance = float(gaps[worst])
        away = walls.gradient(points[worst : worst + 1])[0]
        return np.asarray(p.wall_strength_mps2 * math.exp(min(-clearance / p.wall_range_m, 30.0)) * away)

    # --- plan ----------------------------------------------------------------------

    def _plan(self, obs: Observation) -> PlanResult:
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        p = self.params
        limits = UnicycleLimits(obs.v_max_mps, p.omega_max_radps, p.accel_mps2, p.dt_s)
        robot = obs.robot
        heading_vec = np.array([math.cos(robot.theta_rad), math.sin(robot.theta_rad)])
        v_r = robot.v_mps * heading_vec
        to_goal = np.asarray(obs.goal_W) - robot.position_W
        if float(np.linalg.norm(to_goal)) < 0.15:
            return PlanResult.stopped("at goal")
        move_dir = heading_vec if robot.v_mps > 0.2 else to_goal / np.linalg.norm(to_goal)
        tracks = obs.tracks
        f_goal = self._goal_force(obs, v_r)
        f_human = self._human_forces(obs, v_r, move_dir, tracks)
        f_group = self._group_forces(obs, move_dir, tracks)
        f_wall = self._wall_force(obs, v_r)
        force = f_goal + f_human + f_group + f_wall
        v_next = v_r + force * p.dt_s
        speed = float(np.linalg.norm(v_next))
        if speed > obs.v_max_mps:
            v_next *= obs.v_max_mps / speed
        ttc = time_to_collision(robot.position_W, v_next, tracks, obs.robot_radius_m + p.ttc_padding_m)
        if ttc < p.ttc_brake_s:
            v_next *= ttc / p.ttc_brake_s
        command = track_velocity(robot, v_next, limits)
        states = rollout_twist(robot, command, p.dt_s, p.horizon_steps)
        terms = {
            "goal": float(np.linalg.norm(f_goal)),
            "humans": float(np.linalg.norm(f_human)),
            "groups": float(np.linalg.norm(f_group)),
            "walls": float(np.linalg.norm(f_wall)),
        }
        chosen = ScoredCandidate(states=states, terms=terms, total=float(np.linalg.norm(force)))
        maneuver = label_maneuver(obs, states, horizon_s=p.dt_s * p.horizon_steps)
        return PlanResult(
            command=command,
            maneuver=maneuver,
            chosen=chosen,
            candidates=(chosen,),
            extras={"force_x": float(force[0]), "force_y": float(force[1])},
        )
