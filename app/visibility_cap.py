"""The governor's visibility speed cap: stop before the nearest unseen free space on the path.

The planner of Sharma & How ("Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways") weighs the risk of
people it cannot see; this module is the hard net under it. Whatever the
planner or teleop asks, the robot may drive no faster than the speed from
which it still stops before reaching space it cannot see:

    v * t_react + v^2 / (2 a) + margin <= d
    v_cap(d) = a * (sqrt(t_react^2 + 2 (d - margin) / a) - t_react)   (0 when d <= margin)

``d`` is the distance the robot's body can travel along its commanded motion
before it touches an unseen free cell, ``a`` the governor's acceleration limit.

"Unseen free space" is a cell that is neither visible (``Observation.visible``)
nor occupied in the static map, lies in the free region the robot stands in
(a room behind closed walls holds nobody who can step out, see
``FreeRegions``), and is not covered by a seen human's body. "Along the
commanded motion" is a corridor of the robot's width swept along the arc of
the commanded ``(v, omega)``: rays across the body no more than a cell apart,
sampled every half cell up to the stopping distance at the commanded speed,
each cut at the first wall it meets. A ray's first unseen sample is counted
from the sample before it, so the sampling never lets the robot closer than
the true distance. Everything per tick is a handful of vectorised lookups; the
free-region labelling runs once per static map.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from planner.state import GridSpec, HumanTrack, RobotState

#: fewest rays across the corridor (left edge, centre, right edge)
MIN_RAYS = 3


def stopping_distance_m(v_mps: float, reaction_s: float, accel_mps2: float, margin_m: float) -> float:
    """Distance the robot covers from speed ``v_mps`` until it stands still, plus the margin [m]."""
    v = abs(v_mps)
    return v * reaction_s + v * v / (2.0 * accel_mps2) + margin_m


def stopping_speed_mps(distance_m: float, reaction_s: float, accel_mps2: float, margin_m: float) -> float:
    """The largest speed whose ``stopping_distance_m`` fits in ``distance_m`` [m/s] (0 if none)."""
    room = distance_m - margin_m
    if room <= 0.0:
        return 0.0
    if math.isinf(room):
        return math.inf
    return accel_mps2 * (math.sqrt(reaction_s * reaction_s + 2.0 * room / accel_mps2) - reaction_s)


class FreeRegions:
    """Connected free regions of a static map (scipy.ndimage.label), computed once per map.

    The map is recognised by content (one comparison against a private copy
    per tick, microseconds), so a backend that edits its map array in place
    still gets fresh labels.
    """

    def __init__(self) -> None:
        self._occupied: np.ndarray | None = None
        self._labels = np.zeros((0, 0), dtype=np.int32)
        self._region_of = np.zeros((0, 0), dtype=np.int32)

    def update(self, occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labels of ``occupied``'s free cells and, per cell, the label of the nearest free cell.

        Args:
            occupied: ``(rows, cols)`` bool static map.

        Returns:
            ``(labels, region_of)``: ``labels`` is 0 on occupied cells and the
            4-connected region's number on free ones; ``region_of`` gives every
            cell the region of its nearest free cell (the robot's region even
            when its centre cell is marked occupied).
        """
        occ = np.asarray(occupied, dtype=bool)
        cached = self._occupied
        if cached is not None and occ.shape == cached.shape and np.array_equal(occ, cached):
            return self._labels, self._region_of
        labels, count = ndimage.label(~occ)
        if count and occ.any():
            rows, cols = ndimage.distance_transform_edt(occ, return_distances=False, return_indices=True)
            region_of = labels[rows, cols]
        else:
            region_of = labels
        self._occupied = occ.copy()
        self._labels = labels.astype(np.int32, copy=False)
        self._region_of = np.asarray(region_of, dtype=np.int32)
        return self._labels, self._region_of


def unseen_distance_m(
    robot: RobotState,
    v_mps: float,
    omega_radps: float,
    robot_radius_m: float,
    horizon_m: float,
    grid: GridSpec,
    occupied: np.ndarray,
    visible: np.ndarray,
    regions: FreeRegions,
    tracks: tuple[HumanTrack, ...] = (),
) -> float:
    """How far the robot's body can travel along the commanded arc before it meets unseen free space.

    Args:
        robot: current robot state (pose).
        v_mps: commanded speed (its sign picks forward or reverse) [m/s].
        omega_radps: commanded turn rate (the arc's curvature is ``omega / v``) [rad/s].
        robot_radius_m: robot body radius [m].
        horizon_m: how far to look [m]; space farther away is not searched.
        grid: geometry of ``occupied`` and ``visible``.
        occupied: ``(rows, cols)`` bool static map.
        visible: ``(rows, cols)`` bool cells seen now.
        regions: the free-region cache of this map.
        tracks: seen humans (their bodies are not unseen space).

    Returns:
        The travel distance [m] to the last sample before the first unseen
        free one (0 when the body's edge already touches it), or ``inf`` if
        none lies within ``horizon_m`` before a wall.
    """
    if abs(v_mps) < 1e-9 or horizon_m <= 0.0:
        return math.inf
    labels, region_of = regions.update(occupied)
    step_m = 0.5 * grid.resolution_m
    direction = 1.0 if v_mps > 0.0 else -1.0
    curvature = omega_radps / v_mps  # per metre of signed travel
    n_rays = max(MIN_RAYS, math.ceil(2.0 * robot_radius_m / grid.resolution_m) + 1)
    offsets = np.linspace(-robot_radius_m, robot_radius_m, n_rays)  # (J,)
    # Each ray starts at the body's edge: a point at lateral offset o is reached after travel k*step.
    edge = np.sqrt(np.maximum(robot_radius_m**2 - offsets**2, 0.0))  # (J,)
    travel = np.arange(0.0, horizon_m + step_m, step_m)  # (K,)
    signed = direction * (edge[:, None] + travel[None, :])  # (J, K) arc length along the centre line
    theta0 = robot.theta_rad
    theta = theta0 + curvature * signed
    if abs(curvature) < 1e-6:
        cx = robot.x_m + signed * math.cos(theta0)
        cy = robot.y_m + signed * math.sin(theta0)
    else:
        cx = robot.x_m + (np.sin(theta) - math.sin(theta0)) / curvature
        cy = robot.y_m + (math.cos(theta0) - np.cos(theta)) / curvature
    px = cx - offsets[:, None] * np.sin(theta)
    py = cy + offsets[:, None] * np.cos(theta)
    points = np.stack([px, py], axis=-1)  # (J, K, 2)

    row, col = grid.world_to_cell(points)
    inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
    r = np.clip(row, 0, grid.rows - 1)
    c = np.clip(col, 0, grid.cols - 1)
    blocked = ~inside | occupied[r, c]
    r0, c0 = grid.world_to_cell(robot.position_W)
    home = int(region_of[int(np.clip(r0, 0, grid.rows - 1)), int(np.clip(c0, 0, grid.cols - 1))])
    unseen = ~blocked & ~visible[r, c] & (labels[r, c] == home) & (home != 0)
    if tracks:
        centres = np.array([t.position_W for t in tracks], dtype=float).reshape(-1, 2)
        radii = np.array([t.radius_m for t in tracks], dtype=float) + grid.resolution_m
        gap = np.linalg.norm(points[:, :, None, :] - centres[None, None, :, :], axis=-1)
        unseen &= ~(gap <= radii).any(axis=-1)
    # Each ray ends at its first wall: unseen space behind it is not on the path.
    k_wall = np.where(blocked.any(axis=1), blocked.argmax(axis=1), travel.size)
    k_unseen = np.where(unseen.any(axis=1), unseen.argmax(axis=1), travel.size)
    hits = k_unseen < k_wall
    if not hits.any():
        return math.inf
    # The edge of unseen space lies between the last seen sample and the first unseen one.
    return float(travel[max(0, int(k_unseen[hits].min()) - 1)])
