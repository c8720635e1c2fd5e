"""Compiled loops of ``sim.forces``: the social-force terms of one crowd step.

The social-force crowd (Helbing & Molnár, "Social force model for pedestrian
dynamics", Phys. Rev. E 51, 1995) spends a 50-human step in some eighty small
numpy calls; these loops fuse them, float for float the reference:

- ``pair_geometry``: ``sim.forces.pair_geometry`` (offsets, distances, inverse);
- ``fov_weights``: ``sim.forces.fov_weights``;
- ``agent_sums``: ``sim.forces.agent_pair_accels`` and ``agents_accel``, the
  row sums in numpy's own pairwise order (``planner.fast.base.pairwise_sum``).
  The exponential is left to numpy (``np.exp``): numba's ``exp`` (the C
  library's) differs from numpy's vectorised one in the last bit for about one
  value in twenty;
- ``headings``, ``driving_and_anchors`` and ``total``: ``sim.forces.headings``,
  ``driving_accel`` and ``anchor_accel``, and ``ForceTerms.total_W``.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba, pairwise_sum

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _pair_geometry(pos, vel, with_robot, robot_xy, robot_v):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        m = n + 1 if with_robot else n
        ox = np.empty(m)
        oy = np.empty(m)
        ovx = np.empty(m)
        for j in range(n):
            ox[j] = pos[j, 0]
            oy[j] = pos[j, 1]
            ovx[j] = vel[j, 0]
        if with_robot:
            ox[n] = robot_xy[0]
            oy[n] = robot_xy[1]
            ovx[n] = robot_v[0]
        dx = np.empty((n, m))
        dy = np.empty((n, m))
        dist = np.empty((n, m))
        inv = np.empty((n, m))
        for i in range(n):
            xi, yi = pos[i, 0], pos[i, 1]
            for j in range(m):
                a = xi - ox[j]
                b = yi - oy[j]
                dx[i, j] = a
                dy[i, j] = b
                d = np.inf if j == i else np.sqrt(a * a + b * b)
                if d < 1e-6:
                    d = 1e-6
                dist[i, j] = d
                inv[i, j] = 1.0 / d
        return dx, dy, dist, inv, oy, ovx

    @numba.njit(cache=True, nogil=True)
    def _fov_weights(dx, dy, inv, hx, hy, base, c1):  # type: ignore[no-untyped-def]
        n, m = dx.shape
        w = np.empty((n, m))
        for i in range(n):
            for j in range(m):
                w[i, j] = base - c1 * (dx[i, j] * hx[i] + dy[i, j] * hy[i]) * inv[i, j]
        return w

    @numba.njit(cache=True, nogil=True)
    def _agent_sums(gain, decay, w, inv, dx, dy):  # type: ignore[no-untyped-def]
        n, m = dx.shape
        pair_x = np.empty((n, m))
        pair_y = np.empty((n, m))
        accel = np.empty((n, 2))
        for i in range(n):
            for j in range(m):
                s = gain[i, j] * decay[i, j] * w[i, j] * inv[i, j]
                pair_x[i, j] = s * dx[i, j]
                pair_y[i, j] = s * dy[i, j]
            accel[i, 0] = pairwise_sum(pair_x[i], 0, m)
            accel[i, 1] = pairwise_sum(pair_y[i], 0, m)
        return accel, pair_x, pair_y

    @numba.njit(cache=True, nogil=True)
    def _headings(vel, e, min_speed):  # type: ignore[no-untyped-def]
        n = vel.shape[0]
        out = np.empty((n, 2))
        for k in range(n):
            speed = np.sqrt(vel[k, 0] * vel[k, 0] + vel[k, 1] * vel[k, 1])
            if speed > min_speed:
                out[k, 0] = vel[k, 0] / speed
                out[k, 1] = vel[k, 1] / speed
            else:
                out[k, 0] = e[k, 0]
                out[k, 1] = e[k, 1]
        return out

    @numba.njit(cache=True, nogil=True)
    def _driving_anchors(v0, e, vel, tau, pos, anchors, gain, standing_speed):  # type: ignore[no-untyped-def]
        n = vel.shape[0]
        driving = np.empty((n, 2))
        anchor = np.zeros((n, 2))
        for k in range(n):
            for c in range(2):
                driving[k, c] = (v0[k] * e[k, c] - vel[k, c]) / tau
                if v0[k] < standing_speed:
                    anchor[k, c] = -(gain * (pos[k, c] - anchors[k, c]))
        return driving, anchor

    @numba.njit(cache=True, nogil=True)
    def _total(driving, anchors, agents, walls, obstacles, act):  # type: ignore[no-untyped-def]
        n = driving.shape[0]
        total = np.empty((n, 2))
        for k in range(n):
            for c in range(2):
                total[k, c] = (((driving[k, c] + anchors[k, c]) + agents[k, c]) + walls[k, c]) + obstacles[k, c]
                if not act[k]:
                    total[k, c] = 0.0
        return total


def pair_geometry(
    positions_W: np.ndarray, velocities_W: np.ndarray, robot_xy_W: np.ndarray | None, robot_velocity_W: np.ndarray | None
) -> tuple[np.ndarray, ...]:
    """``sim.forces.pair_geometry``'s arrays: ``dx, dy, dist, inv`` ``(N, M)`` and ``others_y, others_vx`` ``(M,)``."""
    with_robot = robot_xy_W is not None
    rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
    rv = np.zeros(2) if robot_velocity_W is None else np.asarray(robot_velocity_W, dtype=float)
    out: tuple[np.ndarray, ...] = _pair_geometry(positions_W, velocities_W, with_robot, rxy, rv)
    return out


def fov_weights(
    dx_m: np.ndarray, dy_m: np.ndarray, inv_dist_per_m: np.ndarray, headings_W: np.ndarray, fov_lambda: float
) -> np.ndarray:
    """``sim.forces.fov_weights`` from the pair arrays."""
    c1 = 0.5 * (1.0 - fov_lambda)
    hx = np.ascontiguousarray(headings_W[:, 0])
    hy = np.ascontiguousarray(headings_W[:, 1])
    weight: np.ndarray = _fov_weights(dx_m, dy_m, inv_dist_per_m, hx, hy, fov_lambda + c1, c1)
    return weight


def agent_sums(
    gain_mps2: np.ndarray, dist_m: np.ndarray, weights: np.ndarray, inv_dist_per_m: np.ndarray,
    dx_m: np.ndarray, dy_m: np.ndarray, range_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sim.forces.agents_accel`` ``(N, 2)`` and the pair repulsions ``(N, M)`` x and y of ``agent_pair_accels``."""
    decay = dist_m * (-1.0 / range_m)
    np.exp(decay, out=decay)  # numpy's exp, as the reference (see the module docstring)
    out: tuple[np.ndarray, np.ndarray, np.ndarray] = _agent_sums(gain_mps2, decay, weights, inv_dist_per_m, dx_m, dy_m)
    return out


def headings(velocities_W: np.ndarray, desired_directions: np.ndarray, min_speed_mps: float) -> np.ndarray:
    """``sim.forces.headings``."""
    out: np.ndarray = _headings(velocities_W, np.ascontiguousarray(desired_directions), min_speed_mps)
    return out


def driving_and_anchors(
    desired_speeds_mps: np.ndarray, desired_directions: np.ndarray, velocities_W: np.ndarray, tau_s: float,
    positions_W: np.ndarray, anchors_W: np.ndarray, anchor_gain_per_s2: float, standing_speed_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``sim.forces.driving_accel`` and ``anchor_accel``, each ``(N, 2)`` [m/s^2]."""
    out: tuple[np.ndarray, np.ndarray] = _driving_anchors(
        desired_speeds_mps, np.ascontiguousarray(desired_directions), velocities_W, tau_s, positions_W, anchors_W,
        anchor_gain_per_s2, standing_speed_mps,
    )
    return out


def total(
    driving_W: np.ndarray, anchors_W: np.ndarray, agents_W: np.ndarray, walls_W: np.ndarray,
    obstacles_W: np.ndarray, active: np.ndarray,
) -> np.ndarray:
    """``sim.forces.ForceTerms.total_W`` with parked slots zeroed, ``(N, 2)`` [m/s^2]."""
    out: np.ndarray = _total(driving_W, anchors_W, agents_W, walls_W, obstacles_W, active)
    return out


