"""CADRL: collision avoidance with deep reinforcement learning, as a peekpass baseline.

Chen, Y. F., Liu, M., Everett, M. and How, J. P. (2017), "Decentralized
non-communicating multiagent collision avoidance with deep reinforcement
learning", IEEE ICRA.

Each tick the robot picks, from a discrete set of speeds and heading changes,
the action with the best one-step lookahead value
``R(s, a) + gamma^(dt * v_pref) * V(s')``: the robot is propagated along the
action for ``lookahead_s``, the seen humans at constant velocity, the step is
scored with the paper's reward (collision, discomfort, goal) and ``V`` is
the trained value network evaluated on the next joint state, taking the
minimum over robot-human pairs as the paper does for several agents. The
network is trained by ``peekpass train-baseline cadrl`` (``training.baseline``):
first by imitation of a reference policy, then by value iteration with
experience replay in peekpass's simulator.

Departures from the paper, and why:

- The goal of the joint state is a carrot ``lookahead_m`` ahead on the route
  (``common.RouteLine``), not the far end of the hallway: the paper's scenes
  are a few metres across and the value ``gamma^(t_g v_pref)`` of a goal 25 to
  100 m away would be indistinguishable from zero.
- Walls are not in the joint state (CADRL has no static obstacles); actions
  that would bring the robot within ``wall_margin_m`` of a wall of the known
  map during the lookahead get the collision reward. The paper's agents live
  in open space.
- The robot is a unicycle: an action's heading change is executed as a turn
  rate over the lookahead, clipped to the turn-rate limit, and its speed is
  ramped under the acceleration limit.
- The network is trained at the simulator robot's 3 m/s; for another top
  speed (the 1 m/s hardware profile) every speed in the joint state is
  scaled by ``3 / v_pref`` before the network sees it, which leaves the
  value ``gamma^(t_g v_pref)`` of the situation unchanged (time scales
  inversely). The paper trains on a range of preferred speeds instead.
- Humans' velocities come from the tracks (the paper filters observed
  positions); their radii come from the tracks too.
- The reference policy imitated first is peekpass's PSMM baseline (the paper
  imitates ORCA, which peekpass does not ship).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner.baselines.cadrl_state import (
    COLLISION_REWARD,
    GOAL_REWARD,
    SPEED_FEATURES,
    ActionSet,
    closest_approach,
    pad_humans,
    pair_features,
    step_reward,
)
from planner.baselines.common import (
    RouteLine,
    UnicycleLimits,
    WallFieldCache,
    label_maneuver,
    limit_twist,
    nearest_tracks,
    rollout_twist,
    timed_plan,
)
from planner.state import Observation, PlanResult, ScoredCandidate, check_numbers


@dataclass(frozen=True)
class CadrlParams:
    """Lookahead parameters (SI units).

    Attributes:
        gamma: discount per metre of ``t * v_pref`` (the paper's 0.8).
        lookahead_s: duration of the one-step lookahead [s].
        turn_time_s: an action's heading change is commanded as a turn rate over this time [s].
        lookahead_m: distance of the route carrot used as the goal [m].
        goal_tolerance_m: reaching the mission goal within this ends the task [m].
        max_humans: humans (nearest first) in the joint state.
        wall_margin_m: clearance beyond the radius that counts as hitting a wall [m].
        omega_max_radps: top turn rate [rad/s].
        accel_mps2: top acceleration [m/s^2].
        dt_s: control period [s].
        epsilon: probability of a random (non-colliding) action, for exploration in training.
        seed: seed of the exploration.
        trained_v_pref_mps: preferred speed of the training trials [m/s]; joint
            states of a robot with another top speed are rescaled to it.
    """

    gamma: float = 0.8
    lookahead_s: float = 1.2
    turn_time_s: float = 0.4
    lookahead_m: float = 4.0
    goal_tolerance_m: float = 0.3
    max_humans: int = 6
    wall_margin_m: float = 0.05
    omega_max_radps: float = 2.0
    accel_mps2: float = 2.0
    dt_s: float = 0.1
    epsilon: float = 0.0
    seed: int = 0
    trained_v_pref_mps: float = 3.0

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma < 1.0:
            raise ValueError("gamma must be in (0, 1)")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError("epsilon must be in [0, 1]")
        check_numbers(self, skip={"gamma", "epsilon", "seed"})


@dataclass(frozen=True)
class Lookahead:
    """One tick's evaluated actions.

    Attributes:
        goal_W: ``(2,)`` [m] the carrot used as the joint state's goal.
        speeds: ``(A,)`` [m/s]; headings: ``(A,)`` [rad] absolute.
        rewards: ``(A,)`` step rewards; values: ``(A,)`` lookahead values.
        next_features: ``(A, H, F)`` joint states after each action.
        terminal: ``(A,)`` the step ends the task (collision or goal).
        best: index of the chosen action.
    """

    goal_W: np.ndarray
    speeds: np.ndarray
    headings: np.ndarray
    rewards: np.ndarray
    values: np.ndarray
    next_features: np.ndarray
    terminal: np.ndarray
    best: int


class CadrlPlanner:
    """Value-network planner with one-step lookahead (Chen et al. 2017).

    Keyword overrides: any ``CadrlParams`` field, ``weights`` (path of a
    weights file, default the shipped one) or ``value`` (a callable from joint
    states ``(..., F)`` to values, used during training).
    """

    name = "cadrl"

    def __init__(self, **overrides: Any) -> None:
        weights = overrides.pop("weights", None)
        value = overrides.pop("value", None)
        self.params = replace(CadrlParams(), **overrides)
        self.actions = ActionSet()
        self._walls = WallFieldCache()
        self._route = RouteLine()
        self._rng = np.random.default_rng(self.params.seed)
        self._value: Any = value
        self._load_error = ""
        self.meta: dict[str, Any] = {}
        if self._value is None:
            # start-up cost: cadrl_value imports torch, needed only when no value network is passed in
            from planner.baselines.cadrl_value import DEFAULT_WEIGHTS, load_weights

            path = Path(weights) if weights is not None else DEFAULT_WEIGHTS
            try:
                self._value, self.meta = load_weights(path)
            except (OSError, ValueError, RuntimeError) as exc:
                self._load_error = f"cadrl weights unavailable ({path}): {exc}"

    def reset(self) -> None:
        """Forget the route."""
        self._route.reset()

    def set_value(self, value: Any) -> None:
        """Swap the value function (training updates it between episodes)."""
        self._value = value

    def plan(self, obs: Observation) -> PlanResult:
        return timed_plan("cadrl", self._plan, obs)

    def evaluate(self, obs: Observation) -> Lookahead:
        """Score every action by one-step lookahead (no exploration)."""
        assert obs.goal_W is not None and self._value is not None
        p = self.params
        robot = obs.robot
        start = robot.position_W
        goal = self._route.carrot(obs, p.lookahead_m)
        final_goal = np.asarray(obs.goal_W, dtype=float)
        v_pref = obs.v_max_mps
        speeds, headings = self.actions.grid(v_pref, robot.theta_rad)
        vel = np.stack([speeds * np.cos(headings), speeds * np.sin(headings)], axis=1)  # (A, 2)
        end = start[None, :] + vel * p.lookahead_s
        tracks = nearest_tracks(obs, p.max_humans)
        hxy = np.array([t.position_W for t in tracks]).reshape(-1, 2)
        hvel = np.array([t.velocity_W for t in tracks]).reshape(-1, 2)
        hr = np.array([t.radius_m for t in tracks])
        if len(tracks):
            gap = np.min(closest_approach(start, vel, hxy, hvel, p.lookahead_s) - hr[None, :], axis=1)
            gap = gap - obs.robot_radius_m
        else:
            gap = np.full(len(speeds), np.inf)
        walls = self._walls.get(obs)
        mid = start[None, :] + vel * (0.5 * p.lookahead_s)
        clear = np.minimum(walls.distance(mid), walls.distance(end))
        hit_wall = clear < obs.robot_radius_m + p.wall_margin_m
        reached = (
            closest_approach(start, vel, final_goal[None, :], np.zeros((1, 2)), p.lookahead_s)[:, 0]
            < p.goal_tolerance_m
        )
        rewards = step_reward(gap, reached, hit_wall)
        terminal = reached | hit_wall | (gap < 0.0)
        hxy, hvel, hr = pad_humans(start, hxy, hvel, hr, goal)
        hxy_next = hxy[None, :, :] + hvel[None, :, :] * p.lookahead_s
        feats = pair_features(end, vel, headings, goal, v_pref, obs.robot_radius_m, hxy_next, hvel, hr)
        # the value gamma^(t_g v_pref) is unchanged when every speed scales alike:
        # present other robot profiles at the speed the network was trained at
        feats[..., SPEED_FEATURES] *= p.trained_v_pref_mps / v_pref
        # V is a discounted time to goal: keep the network inside its range
        v_next = np.clip(np.min(self._value(feats), axis=1), COLLISION_REWARD, GOAL_REWARD)
        discount = p.gamma ** (p.lookahead_s * v_pref)
        values = np.where(terminal, rewards, rewards + discount * v_next)
        best = int(np.argmax(values))
        return Lookahead(goal, speeds, headings, rewards, values, feats, terminal, best)

    def _plan(self, obs: Observation) -> PlanResult:
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        if self._value is None:
            return PlanResult.stopped(self._load_error or "cadrl has no value network")
        p = self.params
        if float(np.linalg.norm(np.asarray(obs.goal_W) - obs.robot.position_W)) < 0.15:
            return PlanResult.stopped("at goal")
        look = self.evaluate(obs)
        choice = look.best
        if p.epsilon > 0.0 and self._rng.random() < p.epsilon:
            safe = np.flatnonzero(look.rewards > -0.2)
            if len(safe):
                choice = int(self._rng.choice(safe))
        limits = UnicycleLimits(obs.v_max_mps, p.omega_max_radps, p.accel_mps2, p.dt_s)
        turn = float(np.arctan2(math.sin(look.headings[choice] - obs.robot.theta_rad),
                                math.cos(look.headings[choice] - obs.robot.theta_rad)))
        command = limit_twist(obs.robot, float(look.speeds[choice]), turn / p.turn_time_s, limits)
        steps = max(1, int(round(max(p.lookahead_s, 1.0) / p.dt_s)))
        order = np.argsort(-look.values)[:5]
        candidates = []
        for idx in order:
            t = float(np.arctan2(math.sin(look.headings[idx] - obs.robot.theta_rad),
                                 math.cos(look.headings[idx] - obs.robot.theta_rad)))
            cmd = limit_twist(obs.robot, float(look.speeds[idx]), t / p.turn_time_s, limits)
            reward = float(look.rewards[idx])
            future = float(look.values[idx]) - reward
            candidates.append(
                ScoredCandidate(
                    states=rollout_twist(obs.robot, cmd, p.dt_s, steps),
                    terms={"reward": -reward, "future_value": -future},
                    total=-float(look.values[idx]),
                )
            )
        chosen_states = rollout_twist(obs.robot, command, p.dt_s, steps)
        chosen = ScoredCandidate(
            states=chosen_states,
            terms={"reward": -float(look.rewards[choice]),
                   "future_value": -float(look.values[choice] - look.rewards[choice])},
            total=-float(look.values[choice]),
        )
        maneuver = label_maneuver(obs, chosen_states, horizon_s=p.dt_s * steps)
        return PlanResult(
            command=command,
            maneuver=maneuver,
            chosen=chosen,
            candidates=tuple(candidates),
            extras={"value": float(look.values[choice]), "explored": float(choice != look.best)},
        )
