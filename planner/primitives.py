"""Motion primitives: a library of (v, omega) targets and their feasible unicycle rollouts.

Candidate trajectories of the planner of Sharma & How, "Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways"
(§IV) are chains of primitives. A primitive holds a speed target and a
turn-rate target for ``primitive_duration_s``; the rollout approaches each
target no faster than the acceleration and turn-rate-acceleration limits
allow, so every candidate is dynamically feasible and smooth. The unicycle
``x' = v cos(theta), y' = v sin(theta), theta' = omega`` is integrated with the
midpoint rule, vectorised over all candidates at once.

The library is a tree: the first primitive picks an absolute speed target in
``[0, v_max]`` and a turn-rate target; the second changes the speed by at most
one level and picks a new turn rate; later primitives hold the speed and
straighten out (omega target 0). Candidate 0 is always the full stop.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from planner.config import PlannerParams
from planner.fast import base as kernels
from planner.fast import primitives as fast
from planner.state import RobotState

#: Column indices of a rollout row ``(x, y, theta, v, omega)``.
X, Y, THETA, V, OMEGA = range(5)


@dataclass(frozen=True)
class SharedPrefix:
    """Candidates that coincide over their first steps (the primitive tree's first level).

    Attributes:
        steps: how many leading steps (of steps 1..T) the members of a group share.
        group: ``(N,)`` group index of each candidate.
        representative: ``(G,)`` one candidate of each group.
    """

    steps: int
    group: np.ndarray
    representative: np.ndarray

    def subset(self, rows: np.ndarray) -> SharedPrefix:
        """The prefix structure of the candidates ``rows`` (in their new order)."""
        _, first, group = np.unique(self.group[rows], return_index=True, return_inverse=True)
        return SharedPrefix(self.steps, group.reshape(-1), first)


@dataclass(frozen=True)
class Limits:
    """Robot limits a rollout respects.

    Attributes:
        v_max_mps: top speed of the speed targets [m/s].
        a_max_mps2: acceleration limit [m/s^2].
        a_brake_mps2: braking limit [m/s^2].
        omega_max_radps: turn-rate limit of the targets [rad/s].
        omega_acc_max_radps2: turn-rate acceleration limit [rad/s^2].
    """

    v_max_mps: float
    a_max_mps2: float
    a_brake_mps2: float
    omega_max_radps: float
    omega_acc_max_radps2: float

    @staticmethod
    def from_params(params: PlannerParams, v_max_mps: float) -> Limits:
        return Limits(
            v_max_mps=v_max_mps,
            a_max_mps2=params.a_max_mps2,
            a_brake_mps2=params.a_brake_mps2,
            omega_max_radps=params.omega_max_radps,
            omega_acc_max_radps2=params.omega_acc_max_radps2,
        )


@dataclass(frozen=True)
class PrimitiveLibrary:
    """Targets of every candidate.

    Attributes:
        v_targets: ``(N, K)`` [m/s] speed target of each of the K primitives.
        omega_targets: ``(N, K)`` [rad/s] turn-rate target of each primitive.
            Rows with equal first targets roll out identically over the first
            primitive from the same start (``shared_prefix``).
        steps_per_primitive: rollout steps each primitive is held.
        dt_s: rollout step [s].
    """

    v_targets: np.ndarray
    omega_targets: np.ndarray
    steps_per_primitive: int
    dt_s: float

    @functools.cached_property
    def shared_prefix(self) -> SharedPrefix:
        """Candidates with the same first primitive coincide over its steps."""
        first = np.stack([self.v_targets[:, 0], self.omega_targets[:, 0]], axis=1)
        _, representative, group = np.unique(first, axis=0, return_index=True, return_inverse=True)
        return SharedPrefix(self.steps_per_primitive, group.reshape(-1), representative)

    @property
    def size(self) -> int:
        return int(self.v_targets.shape[0])

    def subset(self, rows: np.ndarray) -> PrimitiveLibrary:
        """The candidates ``rows`` only, in that order (the distilled planner's guard scores a subtree)."""
        return PrimitiveLibrary(self.v_targets[rows], self.omega_targets[rows], self.steps_per_primitive, self.dt_s)

    @property
    def horizon_steps(self) -> int:
        return int(self.v_targets.shape[1] * self.steps_per_primitive)


def _levels(count: int, high: float) -> np.ndarray:
    """``count`` values symmetric about 0 in ``[-high, high]`` (just 0 when count is 1)."""
    if count == 1:
        return np.zeros(1)
    return np.linspace(-high, high, count)


def build_library(params: PlannerParams, limits: Limits) -> PrimitiveLibrary:
    """The primitive tree for the current limits; candidate 0 is the full stop."""
    k = max(1, int(np.ceil(params.horizon_steps / params.steps_per_primitive)))
    v_first = np.linspace(0.0, limits.v_max_mps, params.first_speed_levels)
    w_first = _levels(params.first_turn_levels, limits.omega_max_radps)
    v_step = limits.v_max_mps / (params.first_speed_levels - 1)
    dv_branch = _levels(params.branch_speed_levels, v_step * (params.branch_speed_levels // 2))
    w_branch = _levels(params.branch_turn_levels, limits.omega_max_radps)

    v1, w1 = np.meshgrid(v_first, w_first, indexing="ij")
    v1, w1 = v1.ravel(), w1.ravel()
    if k == 1:
        v_t, w_t = v1[:, None], w1[:, None]
    else:
        n1, nb_v, nb_w = v1.size, dv_branch.size, w_branch.size
        v1r = np.repeat(v1, nb_v * nb_w)
        w1r = np.repeat(w1, nb_v * nb_w)
        dv = np.tile(np.repeat(dv_branch, nb_w), n1)
        w2 = np.tile(np.tile(w_branch, nb_v), n1)
        v2 = np.clip(v1r + dv, 0.0, limits.v_max_mps)
        cols_v = [v1r, v2] + [v2] * (k - 2)
        cols_w = [w1r, w2] + [np.zeros_like(w2)] * (k - 2)
        v_t, w_t = np.stack(cols_v, axis=1), np.stack(cols_w, axis=1)
    stop_v = np.zeros((1, k))
    stop_w = np.zeros((1, k))
    return PrimitiveLibrary(
        v_targets=np.vstack([stop_v, v_t]),
        omega_targets=np.vstack([stop_w, w_t]),
        steps_per_primitive=params.steps_per_primitive,
        dt_s=params.dt_s,
    )


def braking_rollouts(starts: np.ndarray, limits: Limits, steps: int, dt_s: float) -> np.ndarray:
    """The full stop (candidate 0's targets, v -> 0 and omega -> 0 at the limits) from each of many states.

    The same closed-form ramps and midpoint integration as ``rollout``, so the
    stop rolled out from a candidate's state one step ahead is the stop the
    next tick's candidate 0 drives, had the robot followed that candidate.

    Args:
        starts: ``(N, 5)`` rows ``(x, y, theta, v, omega)``.
        limits: the robot's limits.
        steps: steps to integrate.
        dt_s: step [s].

    Returns:
        ``(N, steps + 1, 5)``; row 0 is the start state.
    """
    n = starts.shape[0]
    zeros = np.zeros(n)
    v = np.empty((n, steps + 1))
    w = np.empty((n, steps + 1))
    v[:, 0], w[:, 0] = starts[:, V], starts[:, OMEGA]
    v[:, 1:] = _ramp(starts[:, V], zeros, limits.a_max_mps2 * dt_s, limits.a_brake_mps2 * dt_s, steps)
    dw = limits.omega_acc_max_radps2 * dt_s
    w[:, 1:] = _ramp(starts[:, OMEGA], zeros, dw, dw, steps)
    th = np.empty((n, steps + 1))
    th[:, 0] = starts[:, THETA]
    th[:, 1:] = starts[:, THETA, None] + np.cumsum(0.5 * (w[:, :-1] + w[:, 1:]) * dt_s, axis=1)
    th_mid = 0.5 * (th[:, :-1] + th[:, 1:])
    step = 0.5 * (v[:, :-1] + v[:, 1:]) * dt_s
    out = np.empty((n, steps + 1, 5))
    out[:, 0] = starts
    out[:, 1:, X] = starts[:, X, None] + np.cumsum(step * np.cos(th_mid), axis=1)
    out[:, 1:, Y] = starts[:, Y, None] + np.cumsum(step * np.sin(th_mid), axis=1)
    out[:, :, THETA] = th
    out[:, :, V] = v
    out[:, :, OMEGA] = w
    return out


def _ramp(start: np.ndarray, target: np.ndarray, up: float, down: float, steps: int) -> np.ndarray:
    """``(N, steps)`` values after 1..steps steps of approaching ``target`` by at most up/down per step."""
    j = np.arange(1, steps + 1, dtype=float)[None, :]
    rising = np.minimum(target[:, None], start[:, None] + up * j)
    falling = np.maximum(target[:, None], start[:, None] - down * j)
    return np.where((target >= start)[:, None], rising, falling)


def rollout(library: PrimitiveLibrary, robot: RobotState, limits: Limits, horizon_steps: int) -> np.ndarray:
    """Roll every candidate out from ``robot`` under the limits.

    Within a primitive, speed and turn rate ramp towards their targets at the
    limits (closed form of stepping ``v += clip(target - v, -brake dt, accel dt)``);
    heading and position follow by the midpoint rule as cumulative sums.

    Args:
        library: targets of the candidates.
        robot: start state.
        limits: acceleration and turn-rate-acceleration limits.
        horizon_steps: number of steps T to integrate.

    Returns:
        ``(N, T+1, 5)`` rows ``(x, y, theta, v, omega)``; row 0 is the start state.
    """
    n = library.size
    dt = library.dt_s
    if kernels.compiled():  # the same operations as below, as compiled loops
        return fast.rollout_states(
            library.v_targets, library.omega_targets, library.steps_per_primitive, dt,
            (robot.x_m, robot.y_m, robot.theta_rad, robot.v_mps, robot.omega_radps),
            (limits.a_max_mps2 * dt, limits.a_brake_mps2 * dt, limits.omega_acc_max_radps2 * dt),
            horizon_steps,
        )
    t_steps = horizon_steps
    v = np.empty((n, t_steps + 1))
    w = np.empty((n, t_steps + 1))
    v[:, 0] = robot.v_mps
    w[:, 0] = robot.omega_radps
    dv_up, dv_down = limits.a_max_mps2 * dt, limits.a_brake_mps2 * dt
    dw_max = limits.omega_acc_max_radps2 * dt
    segments = library.v_targets.shape[1]
    per = library.steps_per_primitive
    for k in range(segments):
        lo = k * per
        hi = t_steps if k == segments - 1 else min(lo + per, t_steps)
        if lo >= hi:
            break
        v[:, lo + 1 : hi + 1] = _ramp(v[:, lo], library.v_targets[:, k], dv_up, dv_down, hi - lo)
        w[:, lo + 1 : hi + 1] = _ramp(w[:, lo], library.omega_targets[:, k], dw_max, dw_max, hi - lo)
    th = np.empty((n, t_steps + 1))
    th[:, 0] = robot.theta_rad
    th[:, 1:] = robot.theta_rad + np.cumsum(0.5 * (w[:, :-1] + w[:, 1:]) * dt, axis=1)
    th_mid = 0.5 * (th[:, :-1] + th[:, 1:])
    step = 0.5 * (v[:, :-1] + v[:, 1:]) * dt
    out = np.empty((n, t_steps + 1, 5))
    out[:, 0, X] = robot.x_m
    out[:, 0, Y] = robot.y_m
    out[:, 1:, X] = robot.x_m + np.cumsum(step * np.cos(th_mid), axis=1)
    out[:, 1:, Y] = robot.y_m + np.cumsum(step * np.sin(th_mid), axis=1)
    out[:, :, THETA] = th
    out[:, :, V] = v
    out[:, :, OMEGA] = w
    return out
