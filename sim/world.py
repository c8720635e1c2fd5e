"""The hallway world: a corridor, its walls, side areas, static obstacles and occupancy grid.

The main hallway runs along +x from ``x = 0`` to ``x = length_m`` between the
lines ``y = +-width_m / 2`` (world frame ``W`` of ``planner.state``). Its ends
are open unless closed: humans walk in and out there, and rays leaving the grid
simply end at their maximum range.

General geometry is given as free space: ``Area`` rectangles (side rooms, door
openings, cross corridors, the leg of a bend) joined to the main hallway.
Everything inside the grid that no area and no open hallway end covers is
wall. The straight hallway (no areas, both ends open) keeps its exact
two-wall arithmetic everywhere (rasterising, ray casting, wall forces, the
crowd's projection); the general world answers the same questions from the
union of free rectangles (rays) and from a distance field of the wall raster
(clearance and wall normals). Optional static obstacles are axis-aligned boxes
(pillars, carts) rasterised into the same 0.05 m occupancy grid the planner
receives.

This is the environment of the hallway experiments of Sharma & How, "Look
Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation in
Crowded Hallways", grown to hold the unseen spaces (doors, corners) the
paper's risk comes from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planner.state import GridSpec

#: Grid resolution of the static map and the visibility grid [m].
GRID_RESOLUTION_M = 0.05
#: Thickness of wall cells drawn outside each wall in the grid [m].
WALL_THICKNESS_M = 0.25
#: Slope used instead of 1 / 0 for rays parallel to a rectangle side.
_INV_PARALLEL = 1e12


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


@dataclass(frozen=True)
class Area:
    """Free, walkable space ``[x_min, x_max] x [y_min, y_max]`` [m] joined to the hallway.

    A side room, a door opening in a wall, a cross corridor or the leg of a
    bend. Areas that touch or overlap form one free region; rays pass from one
    to the next.

    Attributes:
        kind: what it is, for display and documentation (``room``, ``door``,
            ``corridor``, ``leg``).
    """

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    kind: str = "room"

    def __post_init__(self) -> None:
        if not (self.x_max_m > self.x_min_m and self.y_max_m > self.y_min_m):
            raise ValueError(f"area must have positive extent, got {self}")


class Hallway:
    """A hallway with walls at ``y = +-width/2``, optional areas and boxes.

    Args:
        length_m: main hallway length along x [m], > 0.
        width_m: wall-to-wall width of the main hallway [m], > 0.
        obstacles: static boxes inside the free space.
        areas: free rectangles joined to the main hallway (none: the straight hallway).
        open_ends: whether the ``x = 0`` and the ``x = length_m`` ends are open.

    Attributes:
        grid: geometry of ``static_occupied`` (covers the hallway plus one wall
            thickness on each side, and every area).
        static_occupied: ``(rows, cols)`` bool, read-only: walls and boxes.
        boxes: ``(B, 4)`` rows ``(x_min, y_min, x_max, y_max)`` [m].
        free_rects: ``(K, 4)`` rows ``(x_min, y_min, x_max, y_max)`` [m] of free
            space, the main hallway first (open ends reach to +-inf).
        straight: True for the plain straight hallway (no areas, both ends open).
    """

    def __init__(
        self,
        length_m: float,
        width_m: float,
        obstacles: tuple[Box, ...] = (),
        areas: tuple[Area, ...] = (),
        open_ends: tuple[bool, bool] = (True, True),
    ) -> None:
        if not length_m > 0:
            raise ValueError(f"length_m must be > 0, got {length_m}")
        if not width_m > 0:
            raise ValueError(f"width_m must be > 0, got {width_m}")
        self.length_m = float(length_m)
        self.width_m = float(width_m)
        self.half_width_m = 0.5 * self.width_m
        self.obstacles = tuple(obstacles)
        self.areas = tuple(areas)
        self.open_ends = (bool(open_ends[0]), bool(open_ends[1]))
        self.straight = not self.areas and all(self.open_ends)
        self.boxes = np.array(
            [[b.x_min_m, b.y_min_m, b.x_max_m, b.y_max_m] for b in self.obstacles], dtype=float
        ).reshape(-1, 4)
        h = self.half_width_m
        main = [
            -np.inf if self.open_ends[0] else 0.0,
            -h,
            np.inf if self.open_ends[1] else self.length_m,
            h,
        ]
        self.free_rects = np.array(
            [main] + [[a.x_min_m, a.y_min_m, a.x_max_m, a.y_max_m] for a in self.areas], dtype=float
        )
        res = GRID_RESOLUTION_M
        if self.straight:
            x0, x1 = 0.0, self.length_m
            y0, y1 = -h - WALL_THICKNESS_M, h + WALL_THICKNESS_M
        else:
            t = WALL_THICKNESS_M
            ax0 = min([0.0] + [a.x_min_m for a in self.areas])
            ax1 = max([self.length_m] + [a.x_max_m for a in self.areas])
            x0 = ax0 - (t if ax0 < 0 or not self.open_ends[0] else 0.0)
            x1 = ax1 + (t if ax1 > self.length_m or not self.open_ends[1] else 0.0)
            y0 = min([-h] + [a.y_min_m for a in self.areas]) - t
            y1 = max([h] + [a.y_max_m for a in self.areas]) + t
        rows = int(np.ceil((y1 - y0) / res - 1e-9))
        cols = int(np.ceil((x1 - x0) / res - 1e-9))
        self.grid = GridSpec(origin_x_m=x0, origin_y_m=y0, resolution_m=res, rows=rows, cols=cols)
        walls = self._rasterise_walls()
        self.static_occupied = self._with_boxes(walls)
        self.static_occupied.flags.writeable = False
        self._clearance_m: np.ndarray | None = None
        self._nearest_wall_W: np.ndarray | None = None
        if not self.straight:
            self._build_wall_field(walls)

    # -- rasterising ---------------------------------------------------------
    def _rasterise_walls(self) -> np.ndarray:
        xs, ys = self.grid.cell_centres()
        if self.straight:
            occupied = np.zeros((self.grid.rows, self.grid.cols), dtype=bool)
            occupied[np.abs(ys) >= self.half_width_m, :] = True
            return occupied
        free = np.zeros((self.grid.rows, self.grid.cols), dtype=bool)
        for x_min, y_min, x_max, y_max in self.free_rects:
            in_x = (xs > x_min) & (xs < x_max)
            in_y = (ys > y_min) & (ys < y_max)
            free[np.ix_(in_y, in_x)] = True
        result: np.ndarray = ~free
        return result

    def _with_boxes(self, walls: np.ndarray) -> np.ndarray:
        xs, ys = self.grid.cell_centres()
        occupied = walls.copy()
        for x_min, y_min, x_max, y_max in self.boxes:
            in_x = (xs >= x_min) & (xs <= x_max)
            in_y = (ys >= y_min) & (ys <= y_max)
            occupied[np.ix_(in_y, in_x)] = True
        return occupied

    def _build_wall_field(self, walls: np.ndarray) -> None:
        """Signed clearance to the nearest wall cell and that cell's centre, per grid cell."""
        res = self.grid.resolution_m
        dist_free, idx = ndimage.distance_transform_edt(~walls, return_indices=True)
        dist_wall = ndimage.distance_transform_edt(walls)
        xs, ys = self.grid.cell_centres()
        self._clearance_m = np.where(walls, -(dist_wall - 0.5) * res, (dist_free - 0.5) * res)
        self._nearest_wall_W = np.stack([xs[idx[1]], ys[idx[0]]], axis=-1)

    # -- geometry queries ------------------------------------------------------
    def wall_clearance(self, xy_W: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``(..., 2)`` to the nearest wall (negative inside a wall)."""
        xy = np.asarray(xy_W, dtype=float)
        if self.straight:
            return self.half_width_m - np.abs(xy[..., 1])
        clearance, _ = self._wall_lookup(xy.reshape(-1, 2))
        return clearance.reshape(xy.shape[:-1])

    def wall_normals(self, xy_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance ``(N,)`` [m] and unit normal ``(N, 2)`` away from the nearest wall (general world).

        Raises:
            ValueError: on the straight hallway, whose two walls are handled exactly elsewhere.
        """
        if self.straight:
            raise ValueError("wall_normals is for general geometry; the straight hallway has two wall lines")
        return self._wall_lookup(np.asarray(xy_W, dtype=float).reshape(-1, 2))

    def _wall_lookup(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert self._clearance_m is not None and self._nearest_wall_W is not None
        g = self.grid
        row, col = g.world_to_cell(xy)
        inside = (row >= 0) & (row < g.rows) & (col >= 0) & (col < g.cols)
        r = np.clip(row, 0, g.rows - 1)
        c = np.clip(col, 0, g.cols - 1)
        # The nearest point of the nearest wall cell (a square), exact for axis-aligned walls.
        half = 0.5 * g.resolution_m
        cell = self._nearest_wall_W[r, c]
        away = xy - np.clip(xy, cell - half, cell + half)
        in_wall = self._clearance_m[r, c] < 0
        clearance = np.where(in_wall, self._clearance_m[r, c], np.linalg.norm(away, axis=1))
        # Outside the grid: only the open hallway ends are free; their walls are the two lines.
        h = self.half_width_m
        beyond = ~inside & (np.abs(xy[:, 1]) < h) & (
            ((xy[:, 0] < g.origin_x_m) & self.open_ends[0])
            | ((xy[:, 0] >= g.origin_x_m + g.cols * g.resolution_m) & self.open_ends[1])
        )
        clearance = np.where(inside, clearance, np.where(beyond, h - np.abs(xy[:, 1]), -1.0))
        line = np.stack([np.zeros(len(xy)), -np.sign(xy[:, 1])], axis=1)
        away = np.where(beyond[:, None], line, away)
        norm = np.linalg.norm(away, axis=1)
        normal = np.where(norm[:, None] > 1e-12, away / np.maximum(norm, 1e-12)[:, None], 0.0)
        return clearance, normal

    def ray_free_range(self, ox: np.ndarray, oy: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Distance ``(R,)`` [m] each ray travels inside the free rectangles before a wall.

        The union of intervals the ray spends in each rectangle (slab method),
        grown from 0 until its first gap; 0 for a ray starting in a wall, at
        least 1e9 for one leaving through an open end.
        """
        rect = self.free_rects
        inv_c = 1.0 / np.where(np.abs(c) > 1.0 / _INV_PARALLEL, c, 1.0 / _INV_PARALLEL)
        inv_s = 1.0 / np.where(np.abs(s) > 1.0 / _INV_PARALLEL, s, 1.0 / _INV_PARALLEL)
        with np.errstate(invalid="ignore", over="ignore"):
            tx1 = (rect[None, :, 0] - ox[:, None]) * inv_c[:, None]
            tx2 = (rect[None, :, 2] - ox[:, None]) * inv_c[:, None]
            ty1 = (rect[None, :, 1] - oy[:, None]) * inv_s[:, None]
            ty2 = (rect[None, :, 3] - oy[:, None]) * inv_s[:, None]
        t_in = np.maximum(np.fmin(tx1, tx2), np.fmin(ty1, ty2))
        t_out = np.minimum(np.fmax(tx1, tx2), np.fmax(ty1, ty2))
        ok = t_out > t_in
        reach = np.zeros(len(c))
        for _ in range(len(rect)):
            step = np.where(ok & (t_in <= reach[:, None] + 1e-9) & (t_out > reach[:, None]), t_out, 0.0).max(axis=1)
            grown = step > reach
            if not grown.any():
                break
            reach = np.where(grown, step, reach)
        return reach

    def segment_clear(self, from_W: np.ndarray, to_W: np.ndarray) -> np.ndarray:
        """Whether the straight segments ``from -> to`` ``(N, 2)`` cross no wall (boxes ignored)."""
        a = np.asarray(from_W, dtype=float).reshape(-1, 2)
        b = np.asarray(to_W, dtype=float).reshape(-1, 2)
        d = b - a
        length = np.linalg.norm(d, axis=1)
        if self.straight:
            h = self.half_width_m
            clear: np.ndarray = (np.abs(a[:, 1]) < h) & (np.abs(b[:, 1]) < h)
            return clear
        safe = np.maximum(length, 1e-12)
        free = self.ray_free_range(a[:, 0], a[:, 1], d[:, 0] / safe, d[:, 1] / safe)
        result: np.ndarray = free >= length - 1e-9
        return result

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

    def push_inside(self, positions_W: np.ndarray, radii_m: np.ndarray, active: np.ndarray) -> None:
        """Move active discs that reach into a wall back out along the wall normal, in place."""
        if self.straight:
            h = self.half_width_m
            np.clip(positions_W[:, 1], -h + radii_m, h - radii_m, out=positions_W[:, 1])
            return
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            return
        clearance, normal = self._wall_lookup(positions_W[idx])
        short = clearance < radii_m[idx]
        if short.any():
            k = idx[short]
            positions_W[k] += (radii_m[k] - clearance[short])[:, None] * normal[short]
