"""The hallway world: a straight corridor, its walls, static obstacles and occupancy grid.

The hallway runs along +x from ``x = 0`` to ``x = length_m``; its walls are the
lines ``y = +-width_m / 2`` (world frame ``W`` of ``planner.state``). The ends are
open: humans walk in and out there, and rays leaving the grid simply end at
their maximum range. Optional static obstacles are axis-aligned boxes (pillars,
carts) rasterised into the same 0.05 m occupancy grid the planner receives.

This is the environment of the hallway experiments of Sharma & How, "Look
Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation in
Crowded Hallways".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import GridSpec

#: Grid resolution of the static map and the visibility grid [m].
GRID_RESOLUTION_M = 0.05
#: Thickness of wall cells drawn outside each wall in the grid [m].
WALL_THICKNESS_M = 0.25


@dataclass(frozen=True)
class Box:
    """An axis-aligned static obstacle ``[x_min, x_max] x [y_min, y_max]`` [m]."""

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float

    def __post_init__(self) -> None:
        if not (self.x_max_m > self.x_min_m and self.y_max_m > self.y_min_m):
            raise ValueError(f"box must have positive extent, got {self}")


class Hallway:
    """A straight hallway with walls at ``y = +-width/2`` and optional boxes.

    Args:
        length_m: hallway length along x [m], > 0.
        width_m: wall-to-wall width [m], > 0.
        obstacles: static boxes inside the hallway.

    Attributes:
        grid: geometry of ``static_occupied`` (covers the hallway plus one wall
            thickness on each side).
        static_occupied: ``(rows, cols)`` bool, read-only: walls and boxes.
        boxes: ``(B, 4)`` rows ``(x_min, y_min, x_max, y_max)`` [m].
    """

    def __init__(self, length_m: float, width_m: float, obstacles: tuple[Box, ...] = ()) -> None:
        if not length_m > 0:
            raise ValueError(f"length_m must be > 0, got {length_m}")
        if not width_m > 0:
            raise ValueError(f"width_m must be > 0, got {width_m}")
        self.length_m = float(length_m)
        self.width_m = float(width_m)
        self.half_width_m = 0.5 * self.width_m
        self.obstacles = tuple(obstacles)
        self.boxes = np.array(
            [[b.x_min_m, b.y_min_m, b.x_max_m, b.y_max_m] for b in self.obstacles], dtype=float
        ).reshape(-1, 4)
        res = GRID_RESOLUTION_M
        y0 = -self.half_width_m - WALL_THICKNESS_M
        rows = int(np.ceil((self.width_m + 2 * WALL_THICKNESS_M) / res - 1e-9))
        cols = int(np.ceil(self.length_m / res - 1e-9))
        self.grid = GridSpec(origin_x_m=0.0, origin_y_m=y0, resolution_m=res, rows=rows, cols=cols)
        self.static_occupied = self._rasterise()
        self.static_occupied.flags.writeable = False

    def _rasterise(self) -> np.ndarray:
        xs, ys = self.grid.cell_centres()
        occupied = np.zeros((self.grid.rows, self.grid.cols), dtype=bool)
        occupied[np.abs(ys) >= self.half_width_m, :] = True
        for x_min, y_min, x_max, y_max in self.boxes:
            in_x = (xs >= x_min) & (xs <= x_max)
            in_y = (ys >= y_min) & (ys <= y_max)
            occupied[np.ix_(in_y, in_x)] = True
        return occupied

    def wall_clearance(self, xy_W: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``(..., 2)`` to the nearest wall line (negative outside)."""
        return self.half_width_m - np.abs(np.asarray(xy_W)[..., 1])

    def box_clearance(self, xy_W: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``(N, 2)`` to the nearest box, ``(N,)`` (inf without boxes).

        Points inside a box get a negative distance (minus the depth to its nearest side).
        """
        xy = np.asarray(xy_W, dtype=float).reshape(-1, 2)
        if len(self.boxes) == 0:
            return np.full(len(xy), np.inf)
        lo = self.boxes[None, :, 0:2]
        hi = self.boxes[None, :, 2:4]
        p = xy[:, None, :]
        outside = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        out_dist = np.linalg.norm(outside, axis=-1)
        inside_depth = np.min(np.minimum(p - lo, hi - p), axis=-1)
        dist = np.where(out_dist > 0, out_dist, -np.maximum(inside_depth, 0.0))
        result: np.ndarray = dist.min(axis=1)
        return result

    def nearest_box_points(self, xy_W: np.ndarray) -> np.ndarray:
        """Closest point on any box to each point ``(N, 2)`` -> ``(N, B, 2)`` [m]."""
        xy = np.asarray(xy_W, dtype=float).reshape(-1, 2)
        lo = self.boxes[None, :, 0:2]
        hi = self.boxes[None, :, 2:4]
        result: np.ndarray = np.clip(xy[:, None, :], lo, hi)
        return result

    def is_free(self, xy_W: np.ndarray, radius_m: float) -> np.ndarray:
        """Whether discs of ``radius_m`` at points ``(N, 2)`` fit between walls and boxes."""
        xy = np.asarray(xy_W, dtype=float).reshape(-1, 2)
        free: np.ndarray = (self.wall_clearance(xy) >= radius_m) & (
            self.box_clearance(xy) >= radius_m
        )
        return free
