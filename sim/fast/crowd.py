"""Compiled loops of ``sim.crowd``: the Euler step with its candidate pairs, and the exits.

- ``euler_step``: ``Crowd._integrate``'s Euler step and speed cap, in place
  (shared with the neighbour grid's step, ``sim.fast.crowd_grid``);
- ``euler_and_near_pairs``: that step and the candidate pairs of the projection;
- ``exits``: the walking, unrouted humans past their exit end (``Crowd._cycle_ends``).
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba
from sim.fast import forces, projection

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def euler_step(pos, vel, accel, v0, act, dt, factor, min_cap):  # type: ignore[no-untyped-def]
        """Velocities and positions ``(N, 2)`` one Euler step on, in place, speeds capped at
        ``max(v0 factor, min_cap)`` and parked slots held; returns the largest speed after it."""
        n = pos.shape[0]
        moved = 0.0
        for k in range(n):
            vx = vel[k, 0] + accel[k, 0] * dt
            vy = vel[k, 1] + accel[k, 1] * dt
            cap = max(v0[k] * factor, min_cap)
            speed = np.sqrt(vx * vx + vy * vy)
            if speed > cap:
                ratio = cap / speed
                vx *= ratio
                vy *= ratio
            if not act[k]:
                vx = 0.0
                vy = 0.0
            vel[k, 0] = vx
            vel[k, 1] = vy
            pos[k, 0] += vx * dt
            pos[k, 1] += vy * dt
            s = np.sqrt(vx * vx + vy * vy)
            if s > moved:
                moved = s
        return moved

    @numba.njit(cache=True, nogil=True)
    def _euler_and_near_pairs(pos, vel, accel, v0, act, dt, factor, min_cap, dist, reach, margin):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        moved = euler_step(pos, vel, accel, v0, act, dt, factor, min_cap)
        threshold = 2.0 * (moved * dt) + margin
        count = 0
        for a in range(n):
            if act[a]:
                for b in range(a + 1, n):
                    if act[b] and dist[a, b] - reach[a, b] < threshold:
                        count += 1
        ii = np.empty(count, dtype=np.int64)
        jj = np.empty(count, dtype=np.int64)
        count = 0
        for a in range(n):
            if act[a]:
                for b in range(a + 1, n):
                    if act[b] and dist[a, b] - reach[a, b] < threshold:
                        ii[count] = a
                        jj[count] = b
                        count += 1
        return ii, jj

    @numba.njit(cache=True, nogil=True)
    def _exits(pos, directions, act, routed, length):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        gone = np.zeros(n, dtype=np.bool_)
        for k in range(n):
            if act[k] and not routed[k]:
                gone[k] = (directions[k] > 0 and pos[k, 0] > length) or (directions[k] < 0 and pos[k, 0] < 0.0)
        return gone


def exits(positions_W: np.ndarray, directions: np.ndarray, active: np.ndarray, routed: np.ndarray, length_m: float) -> np.ndarray:
    """Walking, unrouted humans past their exit end ``(N,)`` (``Crowd._cycle_ends``)."""
    out: np.ndarray = _exits(positions_W, directions, active, routed, length_m)
    return out


def euler_and_near_pairs(
    positions_W: np.ndarray, velocities_W: np.ndarray, accel_W: np.ndarray, desired_speeds_mps: np.ndarray,
    active: np.ndarray, dt_s: float, max_speed_factor: float, min_speed_cap_mps: float,
    dist_m: np.ndarray, reach_m: np.ndarray, margin_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Euler step and speed cap in place; the pairs ``(i, j)``, ``i < j``, close enough to be projected."""
    out: tuple[np.ndarray, np.ndarray] = _euler_and_near_pairs(
        positions_W, velocities_W, accel_W, desired_speeds_mps, active, dt_s, max_speed_factor,
        min_speed_cap_mps, dist_m, reach_m, margin_m,
    )
    return out


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) every loop of the dense step now, not inside the first timed step."""
    global _warm
    if _warm or numba is None:
        return
    _warm = True
    pos = np.array([[0.0, 0.0], [1.0, 0.1]])
    vel = np.zeros((2, 2))
    dx, dy, dist, inv, _, _ = forces.pair_geometry(pos, vel, np.array([2.0, 0.0]), None)
    e = np.tile([1.0, 0.0], (2, 1))
    w = forces.fov_weights(dx, dy, inv, forces.headings(vel, e, 0.1), 0.35)
    driving, anchors = forces.driving_and_anchors(np.ones(2), e, vel, 0.5, pos, pos, 2.0, 0.05)
    act = np.ones(2, dtype=bool)
    forces.total(driving, anchors, driving, driving, driving, act)
    exits(pos, np.ones(2), act, ~act, 10.0)
    reach = np.full(dx.shape, 0.5)
    forces.agent_sums(reach, dist, w, inv, dx, dy, 0.3)
    i, j = euler_and_near_pairs(pos, vel, np.zeros((2, 2)), np.ones(2), act, 0.05, 1.3, 0.5, dist, reach, 0.4)
    projection.project_straight(pos, np.full(2, 0.25), act, i, j, np.array([2.0, 0.0]), 0.3, 1.5, 0.002, 20)
