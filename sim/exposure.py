"""Exposure: time during which braking could not have kept the robot clear of hidden people (ground truth).

Issue 30's passive-safety measure. At every physics step, for each human the
robot's sensors did not see in their latest update (hidden), the simulator
knows where they truly are; a hidden human could be anywhere in the
**reachable disc** of radius ``human radius + bound * t`` around that true
position ``t`` seconds later, walking at most ``bound`` [m/s]. The robot's
**braking contingency** from its true state ``(x, y, theta, v, omega)`` brakes
at once at the profile's braking limit ``a`` along its current arc (constant
curvature ``omega / v``) until it is at rest, at ``t_s = |v| / a``. The step is
**exposed** when the contingency's disc meets some hidden human's reachable
disc while the robot still moves, i.e. for some ``t`` in ``[0, t_s)``::

    |p(t) - q| < r_robot + r_human + bound * t

``exposure_s`` sums the exposed steps' durations [s]. It uses the truth, not the
planner's map: what was actually hidden and where those people actually were.
The discs grow in straight lines (through walls), an over-approximation of
where a person can walk, so ``exposure_s`` is an upper bound of the
walls-respecting measure; braking starts without reaction delay, the most a
robot could do from that state.

The check samples ``t`` at the midpoints of ``ceil(t_s / SAMPLE_S)`` equal
intervals of ``[0, t_s)`` and subtracts the most the left side can change
within half an interval, ``(|v| + bound) * dt / 2``, so no exposed instant
between samples is missed (an exposure may start up to that margin early).
"""

from __future__ import annotations

import math

import numpy as np

from planner.state import RobotState

#: Default walking-speed bound of hidden people [m/s] (the planner's ``hidden_speed_bound_mps``).
EXPOSURE_BOUND_MPS = 1.5
#: Largest spacing of the sampled contingency times [s].
SAMPLE_S = 0.01


def braking_arc(state: RobotState, brake_mps2: float, times_s: np.ndarray) -> np.ndarray:
    """Centre positions ``(T, 2)`` [m] at ``times_s`` of braking at ``brake_mps2`` along the current arc.

    Times beyond the stop keep the rest position.
    """
    v = float(state.v_mps)
    t_stop = abs(v) / brake_mps2
    t = np.clip(np.asarray(times_s, dtype=float), 0.0, t_stop)
    s = v * t - math.copysign(0.5 * brake_mps2, v) * t * t
    kappa = float(state.omega_radps) / v if abs(v) > 1e-9 else 0.0
    th0 = float(state.theta_rad)
    if abs(kappa) < 1e-9:
        xy = np.stack([state.x_m + s * math.cos(th0), state.y_m + s * math.sin(th0)], axis=1)
    else:
        th = th0 + kappa * s
        xy = np.stack(
            [state.x_m + (np.sin(th) - math.sin(th0)) / kappa, state.y_m - (np.cos(th) - math.cos(th0)) / kappa], axis=1
        )
    result: np.ndarray = xy
    return result


class ExposureMeter:
    """Accumulates ``exposure_s`` over one episode.

    Args:
        brake_mps2: the robot's braking limit [m/s^2], > 0.
        bound_mps: walking-speed bound of hidden people [m/s], >= 0.
        sample_s: largest spacing of sampled contingency times [s], > 0.

    Raises:
        ValueError: a non-positive braking limit or spacing, or a negative bound.
    """

    def __init__(self, brake_mps2: float, bound_mps: float = EXPOSURE_BOUND_MPS, sample_s: float = SAMPLE_S) -> None:
        if not (brake_mps2 > 0 and sample_s > 0 and bound_mps >= 0):
            raise ValueError(f"need brake_mps2 > 0, sample_s > 0, bound_mps >= 0; got {brake_mps2}, {sample_s}, {bound_mps}")
        self.brake_mps2 = float(brake_mps2)
        self.bound_mps = float(bound_mps)
        self.sample_s = float(sample_s)
        self.exposure_s = 0.0
        self._seen_ids = np.zeros(0, dtype=np.int64)

    def observe(self, seen_ids: np.ndarray) -> None:
        """The ids of the humans the sensors saw in this update (everyone else is hidden until the next)."""
        self._seen_ids = np.asarray(seen_ids, dtype=np.int64).copy()

    def exposed(
        self, state: RobotState, robot_radius_m: float, hidden_W: np.ndarray, hidden_radii_m: np.ndarray
    ) -> bool:
        """Whether the braking contingency from ``state`` meets a reachable disc of the hidden humans while moving."""
        v = abs(float(state.v_mps))
        if v <= 0.0 or len(hidden_W) == 0:
            return False
        t_stop = v / self.brake_mps2
        reach = robot_radius_m + hidden_radii_m
        # Nobody farther than the stopping distance plus their reach at t_stop can meet the contingency.
        d0 = np.hypot(hidden_W[:, 0] - state.x_m, hidden_W[:, 1] - state.y_m)
        stop_m = v * t_stop / 2.0
        near = d0 < reach + self.bound_mps * t_stop + stop_m + 1e-9
        if not near.any():
            return False
        k = max(1, math.ceil(t_stop / self.sample_s - 1e-9))
        dt = t_stop / k
        t = (np.arange(k) + 0.5) * dt
        p = braking_arc(state, self.brake_mps2, t)
        q = hidden_W[near]
        gap = np.hypot(p[:, None, 0] - q[None, :, 0], p[:, None, 1] - q[None, :, 1]) - reach[near][None, :]
        margin = (v + self.bound_mps) * dt / 2.0
        return bool(np.any(gap - self.bound_mps * t[:, None] < margin))

    def step(
        self,
        dt_s: float,
        state: RobotState,
        robot_radius_m: float,
        human_ids: np.ndarray,
        humans_W: np.ndarray,
        radii_m: np.ndarray,
        active: np.ndarray,
    ) -> None:
        """Fold in one physics step: ``dt_s`` counts when the robot's state now is exposed."""
        hidden = np.asarray(active, dtype=bool) & ~np.isin(human_ids, self._seen_ids)
        if self.exposed(state, robot_radius_m, humans_W[hidden], radii_m[hidden]):
            self.exposure_s += dt_s
