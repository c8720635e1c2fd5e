"""The sensor footprint of a candidate's future pose: what it would see, and when.

The visibility-aware unseen risk (``planner.critics.visibility_rho.reveal``) credits a candidate
for the hidden space its own motion reveals, the "look before you leap" of
Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV). This module answers the one
geometric question that needs: from a robot pose (position, heading), is a
point seen? It is seen when it lies inside the footprint (the 360° lidar range,
or the range of the forward or backward camera within its field of view) and
the straight line to it crosses no wall and passes through no occluding human
disc.

Walls come as axis-aligned segments along the boundaries between free and
occupied cells of the static map (``WallSegments``), extracted once per map;
the robot's own sensors ray-cast against the same cells (the simulator's
rasterised walls), so the two agree to a cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import GridSpec


@dataclass(frozen=True)
class Footprint:
    """Ranges and field of view of the robot's sensors (the simulator's defaults).

    Attributes:
        lidar_range_m: range of the 360° laser [m].
        camera_range_m: range of the forward and backward depth cameras [m].
        camera_half_fov_rad: half the horizontal field of view of each camera [rad].
    """

    lidar_range_m: float = 8.0
    camera_range_m: float = 12.0
    camera_half_fov_rad: float = float(np.deg2rad(43.5))

    def covers(self, eye_W: np.ndarray, heading_rad: np.ndarray, target_W: np.ndarray) -> np.ndarray:
        """``(Q,)`` bool: ``target_W (Q, 2)`` lies within range of a sensor at ``eye_W (Q, 2)``
        facing ``heading_rad (Q,)`` (occlusion not considered)."""
        dx, dy = target_W[:, 0] - eye_W[:, 0], target_W[:, 1] - eye_W[:, 1]
        dist2 = dx * dx + dy * dy
        inside = dist2 <= self.lidar_range_m**2
        if self.camera_range_m > self.lidar_range_m:
            along = np.abs(dx * np.cos(heading_rad) + dy * np.sin(heading_rad))
            cam = (dist2 <= self.camera_range_m**2) & (along >= np.sqrt(dist2) * np.cos(self.camera_half_fov_rad))
            inside |= cam
        return inside


@dataclass(frozen=True)
class WallSegments:
    """Boundaries between free and occupied cells as merged axis-aligned segments.

    Attributes:
        start_W: ``(S, 2)`` [m] segment starts.
        end_W: ``(S, 2)`` [m] segment ends.
    """

    start_W: np.ndarray
    end_W: np.ndarray

    @staticmethod
    def empty() -> WallSegments:
        """No walls."""
        return WallSegments(np.zeros((0, 2)), np.zeros((0, 2)))

    @property
    def size(self) -> int:
        return int(self.start_W.shape[0])

    def within(self, bounds_W: tuple[float, float, float, float]) -> WallSegments:
        """The segments that touch the box ``(x_lo, x_hi, y_lo, y_hi)`` [m]."""
        lo = np.minimum(self.start_W, self.end_W)
        hi = np.maximum(self.start_W, self.end_W)
        keep = (hi[:, 0] >= bounds_W[0]) & (lo[:, 0] <= bounds_W[1]) & (hi[:, 1] >= bounds_W[2]) & (
            lo[:, 1] <= bounds_W[3]
        )
        return WallSegments(self.start_W[keep], self.end_W[keep])


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of True along axis 1 of ``mask (A, B)``: ``(line, first, last + 1)`` index arrays."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    line_s, first = np.nonzero(step == 1)
    _, stop = np.nonzero(step == -1)
    return line_s, first, stop


def extract_wall_segments(grid: GridSpec, occupied: np.ndarray) -> WallSegments:
    """Every edge between a free and an occupied cell of ``occupied (rows, cols)``, merged
    along rows and columns into maximal segments (the grid's outer border is not a wall)."""
    occ = np.asarray(occupied, dtype=bool)
    res, x0, y0 = grid.resolution_m, grid.origin_x_m, grid.origin_y_m
    starts, ends = [], []
    # Horizontal edges: between rows r and r + 1 at y = y0 + (r + 1) res.
    line, first, stop = _runs(occ[1:, :] != occ[:-1, :])
    y = y0 + (line + 1) * res
    starts.append(np.stack([x0 + first * res, y], axis=1))
    ends.append(np.stack([x0 + stop * res, y], axis=1))
    # Vertical edges: between cols c and c + 1 at x = x0 + (c + 1) res.
    line, first, stop = _runs((occ[:, 1:] != occ[:, :-1]).T)
    x = x0 + (line + 1) * res
    starts.append(np.stack([x, y0 + first * res], axis=1))
    ends.append(np.stack([x, y0 + stop * res], axis=1))
    return WallSegments(np.concatenate(starts).astype(float), np.concatenate(ends).astype(float))


class WallSegmentCache:
    """``extract_wall_segments`` of the static map, computed once per map."""

    def __init__(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._segments: WallSegments | None = None

    def get(self, grid: GridSpec, occupied: np.ndarray) -> WallSegments:
        occ = np.asarray(occupied, dtype=bool)
        key = (grid, occ.shape, hash(np.packbits(occ).tobytes()))
        if self._segments is None or key != self._key:
            self._segments = extract_wall_segments(grid, occ)
            self._key = key
        return self._segments


def blocked_by_walls(eye_W: np.ndarray, target_W: np.ndarray, walls: WallSegments) -> np.ndarray:
    """``(Q,)`` bool: the segment from ``eye_W (Q, 2)`` to ``target_W (Q, 2)`` crosses a wall.

    Touching a wall's end counts as crossing (a ray grazing a corner is taken as hidden).
    """
    q = eye_W.shape[0]
    if q == 0 or walls.size == 0:
        return np.zeros(q, dtype=bool)
    p, r = eye_W[:, None, :], (target_W - eye_W)[:, None, :]  # (Q, 1, 2)
    a, s = walls.start_W[None, :, :], (walls.end_W - walls.start_W)[None, :, :]  # (1, S, 2)
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]  # (Q, S)
    ap = a - p
    t_num = ap[..., 0] * s[..., 1] - ap[..., 1] * s[..., 0]
    u_num = ap[..., 0] * r[..., 1] - ap[..., 1] * r[..., 0]
    ok = np.abs(denom) > 1e-12
    safe = np.where(ok, denom, 1.0)
    t, u = t_num / safe, u_num / safe
    hit = ok & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)
    return np.asarray(hit.any(axis=1))


def blocked_by_discs(
    eye_W: np.ndarray, target_W: np.ndarray, centre_W: np.ndarray, radius_m: np.ndarray
) -> np.ndarray:
    """``(Q,)`` bool: the segment ``eye -> target`` passes through one of its discs.

    Args:
        eye_W, target_W: ``(Q, 2)`` [m].
        centre_W: ``(Q, D, 2)`` [m] the occluding discs of each ray (padding: far away).
        radius_m: ``(Q, D)`` [m] their radii (padding: 0).
    """
    if centre_W.shape[1] == 0:
        return np.zeros(eye_W.shape[0], dtype=bool)
    seg = target_W - eye_W  # (Q, 2)
    length2 = np.maximum((seg * seg).sum(-1), 1e-12)[:, None]
    rel = centre_W - eye_W[:, None, :]  # (Q, D, 2)
    along = np.clip((rel * seg[:, None, :]).sum(-1) / length2, 0.0, 1.0)
    gap = rel - along[..., None] * seg[:, None, :]
    # A disc that holds the eye or the target is the robot's or the sample's own neighbour, not a screen.
    own = ((rel * rel).sum(-1) <= radius_m**2) | (
        ((centre_W - target_W[:, None, :]) ** 2).sum(-1) <= radius_m**2
    )
    return np.asarray((((gap * gap).sum(-1) < radius_m**2) & ~own).any(axis=1))
