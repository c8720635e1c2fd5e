"""A neighbour grid for large crowds: pair terms over nearby humans only, so a step grows linearly.

The dense step (``sim.forces``, ``sim.fast.forces``) forms every human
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
fewer; they keep the dense, bit-exact step). Compiled with numba (``sim.fast.crowd_grid``);
there is no numpy version (the dense step is the reference).
"""

from __future__ import annotations

import math

import numpy as np

from sim.fast import crowd_grid as fast

#: Centre distance past which two humans' repulsion is dropped [m].
CUTOFF_M = 5.0
#: Crowds with at least this many slots use the grid (smaller ones: the dense, exact step).
GRID_MIN_HUMANS = 256


def truncation_bound_mps2(strength_mps2: float, range_m: float, max_reach_m: float, cutoff_m: float = CUTOFF_M) -> float:
    """Largest repulsion [m/s^2] one dropped pair could have had: ``A exp((reach_max - cutoff) / B)``."""
    return strength_mps2 * math.exp((max_reach_m - cutoff_m) / range_m)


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
        self.start, self.neighbours = fast.neighbours(positions_W, active, cutoff_m)
        self.gaps_m: np.ndarray = fast.gaps(self.start, self.neighbours, positions_W, radii_m)

    def overtake_targets(
        self, lanes_y_m: np.ndarray, positions_W: np.ndarray, velocities_W: np.ndarray, active: np.ndarray,
        radii_m: np.ndarray, directions: np.ndarray, desired_speeds_mps: np.ndarray,
        robot_xy_W: np.ndarray | None, robot_velocity_W: np.ndarray | None, robot_radius_m: float,
        half_width_m: float, lookahead_m: float, margin_mps: float, oncoming_mps: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``sim.steering.overtake_targets`` over the neighbour lists: targets ``(N,)`` [m], overtaking the robot ``(N,)``."""
        rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
        rvx = 0.0 if robot_velocity_W is None else float(robot_velocity_W[0])
        out: tuple[np.ndarray, np.ndarray] = fast.overtake_targets(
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
        out: tuple[np.ndarray, np.ndarray] = fast.agents(
            self.start, self.neighbours, positions_W, active, radii_m, np.ascontiguousarray(headings_W),
            robot_xy_W is not None, rxy, robot_radius_m, strength_mps2, range_m, fov_lambda,
        )
        return out

    def euler_and_near_pairs(
        self, positions_W: np.ndarray, velocities_W: np.ndarray, accel_W: np.ndarray, desired_speeds_mps: np.ndarray,
        active: np.ndarray, dt_s: float, max_speed_factor: float, min_speed_cap_mps: float, margin_m: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Euler step and speed cap in place; the listed pairs ``(i, j)``, ``i < j``, close enough to project."""
        out: tuple[np.ndarray, np.ndarray] = fast.euler_and_listed_pairs(
            positions_W, velocities_W, accel_W, desired_speeds_mps, active, dt_s, max_speed_factor,
            min_speed_cap_mps, self.start, self.neighbours, self.gaps_m, margin_m,
        )
        return out
