"""A neighbour grid for large crowds: pair terms over nearby humans only, so a step grows linearly.

The dense step (``sim.forces``, ``sim.crowd_kernels``) forms every human
against every other body, ``N (N + 1)`` pairs, which for 1000 humans costs more
than everything else together. Helbing & Molnár's agent repulsion ("Social
force model for pedestrian dynamics", Phys. Rev. E 51, 1995) decays as
``A exp((r_i + r_j - d) / B)``; past ``CUTOFF_M`` centre distance it is below

    A exp((2 r_max - CUTOFF_M) / B) = 2.1 exp((0.6 - 5) / 0.3) < 1e-6 m/s^2   (radii up to 0.3 m)

per pair (``truncation_bound_mps2``), so the grid drops those pairs. Humans
are binned into square cells of ``CUTOFF_M``; each looks at the 3 x 3 cells
around its own. Everything else is exact, not truncated:

- the overtaking rule (``sim.steering.overtake_targets``) only looks
  ``overtake_lookahead_m`` (2.5 m) ahead and within the two radii plus 0.1 m
  sideways, well inside the cutoff; ``overtake_targets`` here is the same rule
  over the neighbour lists (same comparisons, same nearest body, ties to the
  lower index as ``np.argmin``), and a test holds them equal;
- the pairs the projection checks (surface gap below twice the step's
  largest move plus 0.4 m) are all within the cutoff for any step under one
  second (``Crowd`` falls back to the dense step otherwise);
- the robot is checked against every human.

``Crowd`` uses the grid from ``GRID_MIN_HUMANS`` slots in the straight
hallway without boxes, routes or sight (every scenario of the project has
fewer; they keep the dense, bit-exact step). Compiled with numba; there is no
numpy version (the dense step is the reference).
"""

from __future__ import annotations

import math

import numpy as np

from sim.crowd_kernels import numba

#: Centre distance past which two humans' repulsion is dropped [m].
CUTOFF_M = 5.0
#: Crowds with at least this many slots use the grid (smaller ones: the dense, exact step).
GRID_MIN_HUMANS = 256


def truncation_bound_mps2(strength_mps2: float, range_m: float, max_reach_m: float, cutoff_m: float = CUTOFF_M) -> float:
    """Largest repulsion [m/s^2] one dropped pair could have had: ``A exp((reach_max - cutoff) / B)``."""
    return strength_mps2 * math.exp((max_reach_m - cutoff_m) / range_m)


if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _scan(i, cell, cols, rows, counts, members, pos, cut2, out, offset, write):  # type: ignore[no-untyped-def]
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
    def _neighbours(pos, act, cutoff):  # type: ignore[no-untyped-def]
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
                start[i + 1] = _scan(i, cell, cols, rows, counts, members, pos, cut2, members, 0, False)
        for i in range(n):
            start[i + 1] += start[i]
        nbr = np.empty(start[n], dtype=np.int64)
        for i in range(n):  # fill
            if cell[i] >= 0:
                _scan(i, cell, cols, rows, counts, members, pos, cut2, nbr, start[i], True)
        for i in range(n):
            nbr[start[i] : start[i + 1]] = np.sort(nbr[start[i] : start[i + 1]])
        return start, nbr

    @numba.njit(cache=True, nogil=True)
    def _overtake_targets(  # type: ignore[no-untyped-def]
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
    def _agents(  # type: ignore[no-untyped-def]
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
    def _euler_and_listed_pairs(  # type: ignore[no-untyped-def]
        pos, vel, accel, v0, act, dt, factor, min_cap, start, nbr, gaps, margin,
    ):
        n = pos.shape[0]
        moved = 0.0
        for k in range(n):
            vx = vel[k, 0] + accel[k, 0] * dt
            vy = vel[k, 1] + accel[k, 1] * dt
            cap = max(v0[k] * factor, min_cap)
            speed = math.sqrt(vx * vx + vy * vy)
            if speed > cap:
                vx *= cap / speed
                vy *= cap / speed
            if not act[k]:
                vx = 0.0
                vy = 0.0
            vel[k, 0] = vx
            vel[k, 1] = vy
            pos[k, 0] += vx * dt
            pos[k, 1] += vy * dt
            moved = max(moved, math.sqrt(vx * vx + vy * vy))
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
    def _gaps(start, nbr, pos, radii):  # type: ignore[no-untyped-def]
        gaps = np.empty(nbr.size)
        for i in range(pos.shape[0]):
            for q in range(start[i], start[i + 1]):
                j = nbr[q]
                dx = pos[i, 0] - pos[j, 0]
                dy = pos[i, 1] - pos[j, 1]
                gaps[q] = math.sqrt(dx * dx + dy * dy) - (radii[i] + radii[j])
        return gaps


class NeighbourGrid:
    """One step's neighbour lists: who is within ``cutoff_m`` of whom, and their surface gaps before the step.

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        active: ``(N,)`` walking slots (parked ones are left out).
        radii_m: ``(N,)`` [m] body radii.
        cutoff_m: neighbour radius [m].

    Attributes:
        start: ``(N + 1,)`` human ``i``'s neighbours are ``neighbours[start[i]:start[i + 1]]``.
        neighbours: their indices, ascending per human.
        gaps_m: surface gap of each listed pair [m].
    """

    def __init__(self, positions_W: np.ndarray, active: np.ndarray, radii_m: np.ndarray, cutoff_m: float = CUTOFF_M):
        self.start, self.neighbours = _neighbours(positions_W, active, cutoff_m)
        self.gaps_m: np.ndarray = _gaps(self.start, self.neighbours, positions_W, radii_m)

    def overtake_targets(
        self, lanes_y_m: np.ndarray, positions_W: np.ndarray, velocities_W: np.ndarray, active: np.ndarray,
        radii_m: np.ndarray, directions: np.ndarray, desired_speeds_mps: np.ndarray,
        robot_xy_W: np.ndarray | None, robot_velocity_W: np.ndarray | None, robot_radius_m: float,
        half_width_m: float, lookahead_m: float, margin_mps: float, oncoming_mps: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``sim.steering.overtake_targets`` over the neighbour lists: targets ``(N,)`` [m], overtaking the robot ``(N,)``."""
        rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
        rvx = 0.0 if robot_velocity_W is None else float(robot_velocity_W[0])
        out: tuple[np.ndarray, np.ndarray] = _overtake_targets(
            self.start, self.neighbours, positions_W, velocities_W, active, radii_m, directions,
            desired_speeds_mps, lanes_y_m, robot_xy_W is not None, rxy, rvx, robot_radius_m, half_width_m,
            lookahead_m, margin_mps, oncoming_mps,
        )
        return out

    def agents(
        self, positions_W: np.ndarray, active: np.ndarray, radii_m: np.ndarray, headings_W: np.ndarray,
        robot_xy_W: np.ndarray | None, robot_radius_m: float, strength_mps2: float, range_m: float, fov_lambda: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The agents term ``(N, 2)`` [m/s^2] over the listed pairs and the robot, and the robot's share ``(N, 2)``."""
        rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
        out: tuple[np.ndarray, np.ndarray] = _agents(
            self.start, self.neighbours, positions_W, active, radii_m, np.ascontiguousarray(headings_W),
            robot_xy_W is not None, rxy, robot_radius_m, strength_mps2, range_m, fov_lambda,
        )
        return out

    def euler_and_near_pairs(
        self, positions_W: np.ndarray, velocities_W: np.ndarray, accel_W: np.ndarray, desired_speeds_mps: np.ndarray,
        active: np.ndarray, dt_s: float, max_speed_factor: float, min_speed_cap_mps: float, margin_m: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Euler step and speed cap in place; the listed pairs ``(i, j)``, ``i < j``, close enough to project."""
        out: tuple[np.ndarray, np.ndarray] = _euler_and_listed_pairs(
            positions_W, velocities_W, accel_W, desired_speeds_mps, active, dt_s, max_speed_factor,
            min_speed_cap_mps, self.start, self.neighbours, self.gaps_m, margin_m,
        )
        return out
