"""What a human can see: the robot, within their own field of view, past walls and people.

Humans of the new scenarios react to the robot only once they can see it, so a
walker hidden behind a corner or a door does not dodge in advance. A human
sees the robot when its centre lies within ``range_m`` and within
``half_fov_rad`` of the human's heading, the straight line to it crosses no
wall (``sim.world.Hallway.segment_clear``) and no other human's body. The
field of view of about 200 degrees follows the horizontal visual field of
people; the social force's anisotropy (Helbing & Molnár 1995) weighs what is
seen, this decides whether the robot is seen at all.
"""

from __future__ import annotations

import numpy as np

from sim.world import Hallway


def sees_robot(
    hallway: Hallway,
    positions_W: np.ndarray,
    headings_W: np.ndarray,
    radii_m: np.ndarray,
    active: np.ndarray,
    robot_xy_W: np.ndarray,
    half_fov_rad: float,
    range_m: float,
) -> np.ndarray:
    """Which humans ``(N,)`` see the robot centre now.

    Args:
        hallway: the walls.
        positions_W: ``(N, 2)`` [m] human centres.
        headings_W: ``(N, 2)`` unit headings.
        radii_m: ``(N,)`` [m] body radii.
        active: ``(N,)`` walking slots (parked ones see nothing and hide nothing).
        robot_xy_W: ``(2,)`` [m] robot centre.
        half_fov_rad: half the field of view [rad].
        range_m: how far a human notices the robot [m].
    """
    n = len(positions_W)
    seen = np.zeros(n, dtype=bool)
    to = np.asarray(robot_xy_W, dtype=float)[None, :] - positions_W
    dist = np.linalg.norm(to, axis=1)
    safe = np.maximum(dist, 1e-9)
    cos_bearing = np.einsum("ij,ij->i", to, headings_W) / safe
    cand = np.flatnonzero(active & (dist <= range_m) & (cos_bearing >= np.cos(half_fov_rad)))
    if len(cand) == 0:
        return seen
    cand = cand[hallway.segment_clear(positions_W[cand], np.broadcast_to(robot_xy_W, (len(cand), 2)))]
    if len(cand) == 0:
        return seen
    u = to[cand] / safe[cand, None]  # (C, 2)
    rel = positions_W[None, :, :] - positions_W[cand, None, :]  # (C, N, 2)
    along = np.einsum("cnk,ck->cn", rel, u)
    perp = np.abs(rel[..., 0] * u[:, None, 1] - rel[..., 1] * u[:, None, 0])
    blocks = (along > 0) & (along < dist[cand, None]) & (perp < radii_m[None, :]) & active[None, :]
    blocks[np.arange(len(cand)), cand] = False
    seen[cand[~blocks.any(axis=1)]] = True
    return seen
