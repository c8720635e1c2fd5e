"""The social-force terms that move the crowd, each a function of its own.

After Helbing & Molnár, "Social force model for pedestrian dynamics" (Phys.
Rev. E 51, 1995), per unit mass, the acceleration of human ``i`` is a sum of
named terms, as PySocialForce sums small ``Force`` classes:

    a_i = (v0_i e_i - v_i) / tau                                   driving
        - k (p_i - anchor_i)           (standing humans only)       anchors
        + sum_j w(phi_ij) A exp((r_i + r_j - d_ij) / B) n_ij        agents (the robot is one of them)
        + A_w exp(-c_iw / B_w) n_iw    (the two hallway walls, or   walls
                                        the nearest wall of a general world)
        + sum_b A_w exp(-c_ib / B_w) n_ib   (boxes)                 obstacles

with the anisotropic field-of-view weight ``w(phi) = lam + (1 - lam)(1 + cos
phi) / 2``, ``phi`` the angle between i's heading and the direction to j.

The terms are summed in the order of ``ForceTerms.SUMMED``. That order, and
every operation inside each term, is the one the crowd has always used:
floating-point addition is not associative, and the golden episodes
(``peekpass golden check``) are compared exactly. For the same reason the
robot is summed inside ``agents`` (numpy's pairwise row sum over humans and
robot fixes the rounding); ``ForceTerms.robot_W`` reports the robot's share
for the human-path-change metric and is not added a second time.

Every function is vectorised over the ``N`` human slots and pure, so each
term can be tested alone. ``sim.crowd.Crowd`` builds the inputs, sums the
terms and integrates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sim.world import Hallway

#: Below this speed a human's heading is their desired direction, not their velocity [m/s].
HEADING_MIN_SPEED_MPS = 0.1
#: Desired speeds below this make a human a standing one, held by an anchor [m/s].
STANDING_SPEED_MPS = 0.05


@dataclass(slots=True)
class Pairs:
    """Every human (rows, ``N``) against every other body (columns, ``M``), for one step.

    Built afresh each step and read only (a slotted, not a frozen, dataclass:
    frozen ones cost microseconds to build, a noticeable share of a 0.2 ms step).

    The columns are the ``N`` humans, then the robot when there is one
    (``M = N + 1``). Parked slots sit far away, so terms against them vanish.

    Attributes:
        dx_m: ``(N, M)`` [m] x of the human minus x of the other body.
        dy_m: ``(N, M)`` [m] the same in y.
        dist_m: ``(N, M)`` [m] centre distance, at least 1e-6; inf against oneself.
        inv_dist_per_m: ``(N, M)`` [1/m] its inverse.
        reach_m: ``(N, M)`` [m] sum of the two radii.
        gain_mps2: ``(N, M)`` [m/s^2] ``A exp(reach / B)``.
        others_y_m: ``(M,)`` [m] y of the other bodies.
        others_vx_mps: ``(M,)`` [m/s] x velocity of the other bodies.
        with_robot: whether the last column is the robot.
    """

    dx_m: np.ndarray
    dy_m: np.ndarray
    dist_m: np.ndarray
    inv_dist_per_m: np.ndarray
    reach_m: np.ndarray
    gain_mps2: np.ndarray
    others_y_m: np.ndarray
    others_vx_mps: np.ndarray
    with_robot: bool

    @property
    def humans(self) -> int:
        """Number of human rows ``N``."""
        return self.dx_m.shape[0]

    def human_gaps_m(self) -> np.ndarray:
        """``(N, N)`` [m] surface gaps between humans (inf on the diagonal)."""
        n = self.humans
        gaps: np.ndarray = self.dist_m[:, :n] - self.reach_m[:, :n]
        return gaps


def pair_geometry(
    positions_W: np.ndarray,
    velocities_W: np.ndarray,
    robot_xy_W: np.ndarray | None,
    robot_velocity_W: np.ndarray | None,
    gain_mps2: np.ndarray,
    reach_m: np.ndarray,
) -> Pairs:
    """Pair geometry of the humans against the humans and (if given) the robot.

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        velocities_W: ``(N, 2)`` [m/s] human velocities.
        robot_xy_W: ``(2,)`` [m] robot centre, or None for a crowd alone.
        robot_velocity_W: ``(2,)`` [m/s] robot velocity (None: standing).
        gain_mps2: ``(N, M)`` [m/s^2] ``A exp((r_i + r_j) / B)``.
        reach_m: ``(N, M)`` [m] ``r_i + r_j``.
    """
    pos = positions_W
    n = len(pos)
    if robot_xy_W is not None:
        ox = np.append(pos[:, 0], robot_xy_W[0])
        oy = np.append(pos[:, 1], robot_xy_W[1])
        rv = np.zeros(2) if robot_velocity_W is None else robot_velocity_W
        ovx = np.append(velocities_W[:, 0], rv[0])
    else:
        ox, oy = pos[:, 0], pos[:, 1]
        ovx = velocities_W[:, 0]
    dx = pos[:, 0:1] - ox[None, :]
    dy = pos[:, 1:2] - oy[None, :]
    dist = np.sqrt(dx * dx + dy * dy)
    np.fill_diagonal(dist[:, :n], np.inf)
    np.maximum(dist, 1e-6, out=dist)
    return Pairs(dx, dy, dist, 1.0 / dist, reach_m, gain_mps2, oy, ovx, robot_xy_W is not None)


def driving_accel(
    desired_speeds_mps: np.ndarray, desired_directions: np.ndarray, velocities_W: np.ndarray, tau_s: float
) -> np.ndarray:
    """Driving term ``(v0 e - v) / tau``, ``(N, 2)`` [m/s^2]: relax towards the desired velocity.

    Args:
        desired_speeds_mps: ``(N,)`` [m/s] v0.
        desired_directions: ``(N, 2)`` unit e (``sim.steering``).
        velocities_W: ``(N, 2)`` [m/s] v.
        tau_s: relaxation time [s].
    """
    accel: np.ndarray = (desired_speeds_mps[:, None] * desired_directions - velocities_W) / tau_s
    return accel


def anchor_accel(
    positions_W: np.ndarray, anchors_W: np.ndarray, desired_speeds_mps: np.ndarray, gain_per_s2: float
) -> np.ndarray:
    """Spring ``-k (p - anchor)`` on standing humans, zero on walkers, ``(N, 2)`` [m/s^2].

    A standing human (desired speed below ``STANDING_SPEED_MPS``) steps aside
    when pressed and comes back, instead of creeping away under the far tails
    of the exponential forces.

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        anchors_W: ``(N, 2)`` [m] the spots they entered at.
        desired_speeds_mps: ``(N,)`` [m/s].
        gain_per_s2: spring constant k [1/s^2].
    """
    accel = np.zeros((len(positions_W), 2))
    standing = desired_speeds_mps < STANDING_SPEED_MPS
    if standing.any():
        accel[standing] = -(gain_per_s2 * (positions_W[standing] - anchors_W[standing]))
    return accel


def headings(velocities_W: np.ndarray, desired_directions: np.ndarray) -> np.ndarray:
    """Unit headings ``(N, 2)``: the velocity's direction when moving, else the desired direction."""
    vel = velocities_W
    speed = np.sqrt(vel[:, 0] ** 2 + vel[:, 1] ** 2)
    moving = speed > HEADING_MIN_SPEED_MPS
    safe_speed = np.where(moving, speed, 1.0)
    heading: np.ndarray = np.where(moving[:, None], vel / safe_speed[:, None], desired_directions)
    return heading


def fov_weights(pairs: Pairs, headings_W: np.ndarray, fov_lambda: float) -> np.ndarray:
    """Anisotropic field of view ``w = lam + (1 - lam)(1 + cos phi) / 2``, ``(N, M)``.

    ``phi`` is the angle between the human's heading and the direction to the
    other body: 1 straight ahead, ``lam`` straight behind.

    Args:
        pairs: pair geometry.
        headings_W: ``(N, 2)`` unit headings (``headings``).
        fov_lambda: lam in [0, 1], the weight of what is straight behind.
    """
    hx, hy = headings_W[:, 0], headings_W[:, 1]
    # cos phi = -(unit offset . heading), the offset pointing from the other body to the human.
    c1 = 0.5 * (1.0 - fov_lambda)
    weight: np.ndarray = (fov_lambda + c1) - c1 * (pairs.dx_m * hx[:, None] + pairs.dy_m * hy[:, None]) * pairs.inv_dist_per_m
    return weight


def agent_pair_accels(pairs: Pairs, weights: np.ndarray, range_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Repulsion ``w A exp((r_i + r_j - d) / B) n_ij`` of each body on each human, x and y ``(N, M)`` [m/s^2].

    Args:
        pairs: pair geometry (its ``gain_mps2`` holds ``A exp((r_i + r_j) / B)``).
        weights: ``(N, M)`` field-of-view weights (``fov_weights``).
        range_m: B, decay length [m].
    """
    # Force / distance, so that multiplying by (dx, dy) gives the vector.
    scale = pairs.gain_mps2 * np.exp(pairs.dist_m * (-1.0 / range_m)) * weights * pairs.inv_dist_per_m
    return scale * pairs.dx_m, scale * pairs.dy_m


def agents_accel(pair_x: np.ndarray, pair_y: np.ndarray) -> np.ndarray:
    """Agents term ``(N, 2)`` [m/s^2]: the pair repulsions summed over the other bodies (robot included)."""
    accel = np.empty((pair_x.shape[0], 2))
    accel[:, 0] = pair_x.sum(axis=1)
    accel[:, 1] = pair_y.sum(axis=1)
    return accel


def wall_accel(
    positions_W: np.ndarray, radii_m: np.ndarray, half_width_m: float, strength_mps2: float, range_m: float
) -> np.ndarray:
    """Repulsion ``A_w exp(-clearance / B_w)`` of the walls at ``y = +-half_width_m``, ``(N, 2)`` [m/s^2].

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        radii_m: ``(N,)`` [m] body radii.
        half_width_m: half the hallway width [m].
        strength_mps2: A_w, repulsion at contact [m/s^2].
        range_m: B_w, decay length [m].
    """
    h = half_width_m
    c_top = h - positions_W[:, 1] - radii_m
    c_bot = positions_W[:, 1] + h - radii_m
    accel = np.zeros((len(positions_W), 2))
    accel[:, 1] = strength_mps2 * (np.exp(-np.maximum(c_bot, 0.0) / range_m) - np.exp(-np.maximum(c_top, 0.0) / range_m))
    return accel


def wall_field_accel(
    hallway: Hallway, positions_W: np.ndarray, radii_m: np.ndarray, strength_mps2: float, range_m: float
) -> np.ndarray:
    """Repulsion ``A_w exp(-clearance / B_w)`` of the nearest wall of a general world, ``(N, 2)`` [m/s^2].

    Rooms, doors, corridors and bends (``sim.world.Area``): the clearance and
    the normal away from the nearest wall come from the distance field of the
    wall raster (``Hallway.wall_normals``). Only the nearest wall pushes, where
    the straight hallway's ``wall_accel`` sums both of its wall lines (that
    term is kept, float for float, for the straight hallway).

    Args:
        hallway: a general world (``hallway.straight`` False).
        positions_W: ``(N, 2)`` [m] human centres (parked slots far away get no force).
        radii_m: ``(N,)`` [m] body radii.
        strength_mps2: A_w, repulsion at contact [m/s^2].
        range_m: B_w, decay length [m].
    """
    accel = np.zeros((len(positions_W), 2))
    finite = np.all(np.isfinite(positions_W), axis=1) & (np.abs(positions_W[:, 0]) < 1.0e3)
    if not finite.any():
        return accel
    clearance, normal = hallway.wall_normals(positions_W[finite])
    gap = np.maximum(clearance - radii_m[finite], 0.0)
    accel[finite] = (strength_mps2 * np.exp(-gap / range_m))[:, None] * normal
    return accel


def obstacle_accel(
    hallway: Hallway, positions_W: np.ndarray, radii_m: np.ndarray, strength_mps2: float, range_m: float
) -> np.ndarray:
    """Repulsion ``A_w exp(-clearance / B_w)`` of every box, summed, ``(N, 2)`` [m/s^2].

    Args:
        hallway: holds the boxes (none: the term is zero).
        positions_W: ``(N, 2)`` [m] human centres.
        radii_m: ``(N,)`` [m] body radii.
        strength_mps2: A_w, repulsion at contact [m/s^2].
        range_m: B_w, decay length [m].
    """
    if len(hallway.boxes) == 0:
        return np.zeros((len(positions_W), 2))
    near = hallway.nearest_box_points(positions_W)  # (N, B, 2)
    d = positions_W[:, None, :] - near
    dist = np.maximum(np.linalg.norm(d, axis=-1), 1e-6)
    clearance = np.maximum(dist - radii_m[:, None], 0.0)
    mag = strength_mps2 * np.exp(-clearance / range_m)
    accel: np.ndarray = (mag[..., None] * d / dist[..., None]).sum(axis=1)
    return accel


def robot_accel(
    pairs: Pairs,
    pair_x: np.ndarray,
    pair_y: np.ndarray,
    overtaking_robot: np.ndarray,
    desired_speeds_mps: np.ndarray,
    desired_directions: np.ndarray,
    lane_directions: np.ndarray | None,
    tau_s: float,
) -> np.ndarray:
    """The robot's share of each human's acceleration, ``(N, 2)`` [m/s^2] (zero without a robot).

    Its social force (the robot's column of the agents' pair repulsions) plus,
    for a human overtaking the robot, the change of their driving term against
    aiming for their lane as if the robot were absent. Already contained in
    the agents and driving terms; kept for the counterfactual human-path-change
    metric (``sim.crowd.Crowd.robot_deviation_W``).

    Args:
        pairs: pair geometry.
        pair_x: ``(N, M)`` [m/s^2] x pair repulsions (``agent_pair_accels``).
        pair_y: ``(N, M)`` [m/s^2] y pair repulsions.
        overtaking_robot: ``(N,)`` humans whose target is beside the robot.
        desired_speeds_mps: ``(N,)`` [m/s].
        desired_directions: ``(N, 2)`` unit e, with overtaking.
        lane_directions: ``(N, 2)`` unit e towards the lane alone; needed
            only when someone overtakes the robot.
        tau_s: relaxation time [s].
    """
    accel = np.zeros((pairs.humans, 2))
    if not pairs.with_robot:
        return accel
    accel[:, 0] = pair_x[:, -1]
    accel[:, 1] = pair_y[:, -1]
    if overtaking_robot.any():
        if lane_directions is None:
            raise ValueError("lane_directions is needed when someone overtakes the robot")
        k = overtaking_robot
        v0 = desired_speeds_mps[:, None]
        accel[k] += (v0[k] * (desired_directions[k] - lane_directions[k])) / tau_s
    return accel


@dataclass(slots=True)
class ForceTerms:
    """One step's force terms on every human slot, each ``(N, 2)`` [m/s^2]; read only.

    Attributes:
        driving_W: ``driving_accel``.
        anchors_W: ``anchor_accel``.
        agents_W: ``agents_accel``, the robot's repulsion included.
        walls_W: ``wall_accel``.
        obstacles_W: ``obstacle_accel``.
        robot_W: ``robot_accel``, the robot's share of ``driving_W`` and
            ``agents_W``; reported, not summed again.
    """

    #: The terms ``total_W`` adds, in this order.
    SUMMED: ClassVar[tuple[str, ...]] = ("driving", "anchors", "agents", "walls", "obstacles")

    driving_W: np.ndarray
    anchors_W: np.ndarray
    agents_W: np.ndarray
    walls_W: np.ndarray
    obstacles_W: np.ndarray
    robot_W: np.ndarray

    def total_W(self) -> np.ndarray:
        """Sum of the terms in ``SUMMED`` order, ``(N, 2)`` [m/s^2], a new array."""
        total = self.driving_W + self.anchors_W
        total += self.agents_W
        total += self.walls_W
        total += self.obstacles_W
        return total
