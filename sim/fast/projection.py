"""Compiled loop of ``sim.projection``: the overlap projection in the straight hallway without boxes.

``project_straight`` is ``sim.projection.project`` for that hallway, the same
float operations in the same order (``bincount`` sums in index order).
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _project_straight(pos, r, act, ii, jj, with_robot, rxy, rr, half_width, tol, iterations):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        k_pairs = ii.size
        dxs = np.empty(k_pairs)
        dys = np.empty(k_pairs)
        dists = np.empty(k_pairs)
        overlaps = np.empty(k_pairs)
        rxs = np.empty(n)
        rys = np.empty(n)
        rds = np.empty(n)
        ovs = np.zeros(n)
        sum_ix = np.empty(n)
        sum_iy = np.empty(n)
        sum_jx = np.empty(n)
        sum_jy = np.empty(n)
        for _ in range(iterations):
            worst_pair = -np.inf
            for k in range(k_pairs):
                a, b = ii[k], jj[k]
                dx = pos[a, 0] - pos[b, 0]
                dy = pos[a, 1] - pos[b, 1]
                d = max(np.sqrt(dx * dx + dy * dy), 1e-9)
                ov = (r[a] + r[b]) - d
                dxs[k], dys[k], dists[k], overlaps[k] = dx, dy, d, ov
                if ov > worst_pair:
                    worst_pair = ov
            worst_robot = -np.inf
            for k in range(n):
                if with_robot:
                    x = pos[k, 0] - rxy[0]
                    y = pos[k, 1] - rxy[1]
                    d = max(np.sqrt(x * x + y * y), 1e-9)
                    rxs[k], rys[k], rds[k] = x, y, d
                    ovs[k] = r[k] + rr - d if act[k] else 0.0
                else:
                    ovs[k] = 0.0
                if ovs[k] > worst_robot:
                    worst_robot = ovs[k]
            worst = max(worst_pair if k_pairs else 0.0, worst_robot if n else 0.0)
            if worst <= tol:
                break
            for k in range(n):
                sum_ix[k] = 0.0
                sum_iy[k] = 0.0
                sum_jx[k] = 0.0
                sum_jy[k] = 0.0
            for k in range(k_pairs):
                push = 0.5 * overlaps[k] / dists[k] if overlaps[k] > 0 else 0.0
                px = push * dxs[k]
                py = push * dys[k]
                sum_ix[ii[k]] += px
                sum_iy[ii[k]] += py
                sum_jx[jj[k]] += px
                sum_jy[jj[k]] += py
            for k in range(n):
                pos[k, 0] += sum_ix[k] - sum_jx[k]
                pos[k, 1] += sum_iy[k] - sum_jy[k]
                if ovs[k] > 0:
                    pos[k, 0] += ovs[k] * rxs[k] / rds[k]
                    pos[k, 1] += ovs[k] * rys[k] / rds[k]
                pos[k, 1] = min(max(pos[k, 1], -half_width + r[k]), half_width - r[k])
        for k in range(n):
            pos[k, 1] = min(max(pos[k, 1], -half_width + r[k]), half_width - r[k])


def project_straight(
    positions_W: np.ndarray, radii_m: np.ndarray, active: np.ndarray, i: np.ndarray, j: np.ndarray,
    robot_xy_W: np.ndarray | None, robot_radius_m: float, half_width_m: float, tolerance_m: float, iterations: int,
) -> None:
    """``sim.projection.project`` in the straight hallway without boxes, in place."""
    rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
    _project_straight(
        positions_W, radii_m, active, i, j, robot_xy_W is not None, rxy, robot_radius_m, half_width_m,
        tolerance_m, iterations,
    )


