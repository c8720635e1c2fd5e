"""Compiled loops of ``sim.crowd_grid``: the neighbour lists and the pair terms over them.

``sim.crowd_grid.NeighbourGrid`` calls these; there is no numpy version (the
dense step, ``sim.forces`` and ``sim.fast.forces``, is the reference). The
Euler step is ``sim.fast.crowd.euler_step``, the dense step's.
"""

from __future__ import annotations

import math

import numpy as np

from planner.fast.base import numba
from sim.fast.crowd import euler_step

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def scan(i, cell, cols, rows, counts, members, pos, cut2, out, offset, write):  # type: ignore[no-untyped-def]
        """Human ``i``'s neighbours within ``sqrt(cut2)`` in the 3 x 3 cells round its own: count (and write)."""
        ci, ri = cell[i] % cols, cell[i] // cols
        m = 0
        for rr in range(max(ri - 1, 0), min(ri + 2, rows)):
            for cc in range(max(ci - 1, 0), min(ci + 2, cols)):
                c = cc + cols * rr
                for q in range(counts[c], counts[c + 1]):
                    j = members[q]
                    if j == i:
                        continue
                    dx = pos[i, 0] - pos[j, 0]
                    dy = pos[i, 1] - pos[j, 1]
                    if dx * dx + dy * dy < cut2:
                        if write:
                            out[offset + m] = j
                        m += 1
        return m

    @numba.njit(cache=True, nogil=True)
    def neighbours(pos, act, cutoff):  # type: ignore[no-untyped-def]
        """CSR lists of the active humans within ``cutoff`` of each active human, ascending."""
        n = pos.shape[0]
        x_min, y_min = np.inf, np.inf
        x_max, y_max = -np.inf, -np.inf
        for k in range(n):
            if act[k]:
                x_min = min(x_min, pos[k, 0])
                y_min = min(y_min, pos[k, 1])
                x_max = max(x_max, pos[k, 0])
                y_max = max(y_max, pos[k, 1])
        start = np.zeros(n + 1, dtype=np.int64)
        if not x_min <= x_max:
            return start, np.zeros(0, dtype=np.int64)
        cols = int((x_max - x_min) / cutoff) + 1
        rows = int((y_max - y_min) / cutoff) + 1
        cell = np.full(n, -1, dtype=np.int64)
        counts = np.zeros(cols * rows + 1, dtype=np.int64)
        for k in range(n):
            if act[k]:
                c = int((pos[k, 0] - x_min) / cutoff) + cols * int((pos[k, 1] - y_min) / cutoff)
                cell[k] = c
                counts[c + 1] += 1
        for c in range(cols * rows):
            counts[c + 1] += counts[c]
        fill = counts[:-1].copy()
        members = np.empty(counts[-1], dtype=np.int64)
        for k in range(n):  # ascending, so each cell lists its humans in index order
            if cell[k] >= 0:
                members[fill[cell[k]]] = k
                fill[cell[k]] += 1
        cut2 = cutoff * cutoff
        for i in range(n):  # count
            if cell[i] >= 0:
                start[i + 1] = scan(i, cell, cols, rows, counts, members, pos, cut2, members, 0, False)
        for i in range(n):
            start[i + 1] += start[i]
        nbr = np.empty(start[n], dtype=np.int64)
        for i in range(n):  # fill
            if cell[i] >= 0:
                scan(i, cell, cols, rows, counts, members, pos, cut2, nbr, start[i], True)
        for i in range(n):
            nbr[start[i] : start[i + 1]] = np.sort(nbr[start[i] : start[i + 1]])
        return start, nbr

    @numba.njit(cache=True, nogil=True)
    def overtake_targets(  # type: ignore[no-untyped-def]
        start, nbr, pos, vel, act, radii, directions, v0, lanes, with_robot, robot_xy, robot_vx, robot_r,
        half_width, lookahead, margin, oncoming,
    ):
        n = pos.shape[0]
        target = lanes.copy()
        by_robot = np.zeros(n, dtype=np.bool_)
        for i in range(n):
            if not act[i]:
                continue
            d = directions[i]
            best_ahead = np.inf
            best = -1
            best_y = 0.0
            best_reach = 0.0
            for q in range(start[i], start[i + 1]):
                j = nbr[q]
                ahead = -(pos[i, 0] - pos[j, 0]) * d
                along = vel[j, 0] * d
                reach = radii[i] + radii[j]
                if (along > -oncoming) and (along < v0[i] - margin) and ahead > 0 and ahead < lookahead:
                    if abs(pos[i, 1] - pos[j, 1]) < reach + 0.1 and ahead < best_ahead:
                        best_ahead, best, best_y, best_reach = ahead, j, pos[j, 1], reach
            if with_robot:
                ahead = -(pos[i, 0] - robot_xy[0]) * d
                along = robot_vx * d
                reach = radii[i] + robot_r
                if (along > -oncoming) and (along < v0[i] - margin) and ahead > 0 and ahead < lookahead:
                    if abs(pos[i, 1] - robot_xy[1]) < reach + 0.1 and ahead < best_ahead:
                        best_ahead, best, best_y, best_reach = ahead, n, robot_xy[1], reach
            if best < 0:
                continue
            offset = best_reach + 0.15
            limit = half_width - radii[i]
            left = best_y + d * offset
            right = best_y - d * offset
            if abs(left) <= limit:
                want = left
            elif abs(right) <= limit:
                want = right
            else:
                want = lanes[i]
            target[i] = want
            by_robot[i] = with_robot and best == n and want != lanes[i]
        return target, by_robot

    @numba.njit(cache=True, nogil=True)
    def agents(  # type: ignore[no-untyped-def]
        start, nbr, pos, act, radii, heading, with_robot, robot_xy, robot_r, strength, range_m, fov_lambda,
    ):
        n = pos.shape[0]
        c1 = 0.5 * (1.0 - fov_lambda)
        base = fov_lambda + c1
        accel = np.zeros((n, 2))
        robot = np.zeros((n, 2))
        for i in range(n):
            if not act[i]:
                continue
            hx, hy = heading[i, 0], heading[i, 1]
            sx, sy = 0.0, 0.0
            for q in range(start[i], start[i + 1]):
                j = nbr[q]
                dx = pos[i, 0] - pos[j, 0]
                dy = pos[i, 1] - pos[j, 1]
                d = max(math.sqrt(dx * dx + dy * dy), 1e-6)
                inv = 1.0 / d
                w = base - c1 * (dx * hx + dy * hy) * inv
                s = strength * math.exp((radii[i] + radii[j] - d) / range_m) * w * inv
                sx += s * dx
                sy += s * dy
            if with_robot:
                dx = pos[i, 0] - robot_xy[0]
                dy = pos[i, 1] - robot_xy[1]
                d = max(math.sqrt(dx * dx + dy * dy), 1e-6)
                inv = 1.0 / d
                w = base - c1 * (dx * hx + dy * hy) * inv
                s = strength * math.exp((radii[i] + robot_r - d) / range_m) * w * inv
                robot[i, 0] = s * dx
                robot[i, 1] = s * dy
                sx += s * dx
                sy += s * dy
            accel[i, 0] = sx
            accel[i, 1] = sy
        return accel, robot

    @numba.njit(cache=True, nogil=True)
    def euler_and_listed_pairs(  # type: ignore[no-untyped-def]
        pos, vel, accel, v0, act, dt, factor, min_cap, start, nbr, gaps, margin,
    ):
        n = pos.shape[0]
        moved = euler_step(pos, vel, accel, v0, act, dt, factor, min_cap)
        threshold = 2.0 * (moved * dt) + margin
        count = 0
        for i in range(n):
            for q in range(start[i], start[i + 1]):
                if nbr[q] > i and gaps[q] < threshold:
                    count += 1
        ii = np.empty(count, dtype=np.int64)
        jj = np.empty(count, dtype=np.int64)
        count = 0
        for i in range(n):
            for q in range(start[i], start[i + 1]):
                if nbr[q] > i and gaps[q] < threshold:
                    ii[count] = i
                    jj[count] = nbr[q]
                    count += 1
        return ii, jj

    @numba.njit(cache=True, nogil=True)
    def gaps(start, nbr, pos, radii):  # type: ignore[no-untyped-def]
        out = np.empty(nbr.size)
        for i in range(pos.shape[0]):
            for q in range(start[i], start[i + 1]):
                j = nbr[q]
                dx = pos[i, 0] - pos[j, 0]
                dy = pos[i, 1] - pos[j, 1]
                out[q] = math.sqrt(dx * dx + dy * dy) - (radii[i] + radii[j])
        return out
