"""Ray-cast sensors: a 360° lidar and two depth-camera fans, occluded by walls and bodies.

The robot of Sharma & How ("Look Before You Leap", §V) carries a 2D laser
scanner and a forward- and a backward-facing depth camera. Here each sensor is
a fan of rays cast against the hallway walls, the static boxes and every human
disc (vectorised ray-line, ray-box slab and ray-circle intersection); the first
hit ends a ray. In a general world (side rooms, doors, cross corridors, bends:
``sim.world.Area``) the walls are wherever a ray leaves the union of free
rectangles (``Hallway.ray_free_range``), so rooms are seen only through their
doors and a corner hides what is round it. From the ray ranges follow:

- the lidar hit points (walls and bodies), optionally with range noise;
- which humans are seen (some ray's first hit is their body);
- the visibility grid Y(t): a cell is seen when its centre lies, for some
  sensor, inside the fan and no farther than the range of the ray through it
  (plus half a cell, so the cell a ray ends in counts as seen). Cells behind a
  human's body, beyond a wall or out of range stay unseen.
- optionally the lidar's own visibility grid (``update(..., lidar_visibility=True)``):
  the cells the lidar's rays and 8 m range cover, the cameras left out. A planner whose
  people come from a lidar tracker must count only those as seen: space only the
  cameras cover is space where that perception cannot detect a person.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.world import Hallway


@dataclass(frozen=True)
class SensorParams:
    """Sensor geometry and noise.

    Attributes:
        lidar_rays: rays of the 360° lidar.
        lidar_range_m: lidar maximum range [m].
        camera_rays: rays per depth-camera fan.
        camera_fov_rad: horizontal field of view of each camera [rad].
        camera_range_m: camera maximum range [m].
        camera_offset_m: cameras sit this far ahead of / behind the robot centre [m].
        range_noise_std_m: Gaussian noise on reported lidar ranges [m] (0: none).
        track_noise_std_m: Gaussian noise on reported track positions [m] (0: none).
    """

    lidar_rays: int = 1440
    lidar_range_m: float = 8.0
    camera_rays: int = 256
    camera_fov_rad: float = float(np.deg2rad(87.0))
    camera_range_m: float = 12.0
    camera_offset_m: float = 0.2
    range_noise_std_m: float = 0.0
    track_noise_std_m: float = 0.0

    def __post_init__(self) -> None:
        if self.lidar_rays < 8 or self.camera_rays < 2:
            raise ValueError("lidar_rays must be >= 8 and camera_rays >= 2")
        if not (self.lidar_range_m > 0 and self.camera_range_m > 0):
            raise ValueError("sensor ranges must be > 0")
        if not 0 < self.camera_fov_rad < 2 * np.pi:
            raise ValueError(f"camera_fov_rad must be in (0, 2 pi), got {self.camera_fov_rad}")
        if self.range_noise_std_m < 0 or self.track_noise_std_m < 0:
            raise ValueError("noise standard deviations must be >= 0")


@dataclass(frozen=True)
class SensorReading:
    """One sensor update.

    Attributes:
        lidar_ranges_m: ``(L,)`` [m] lidar ranges (max range where nothing was hit).
        laser_W: ``(K, 2)`` [m] lidar hit points (rays that hit something in range).
        seen_humans: ``(H,)`` bool, humans some ray hit first.
        visible: ``(rows, cols)`` bool visibility grid on the hallway grid.
        lidar_seen_humans: ``(H,)`` bool, humans some lidar ray hit first (the
            cameras' rays left out: what a lidar tracker can see).
        lidar_visible: ``(rows, cols)`` bool, the cells the lidar alone sees (its rays
            and range, the cameras left out), or None when not asked for.
    """

    lidar_ranges_m: np.ndarray
    laser_W: np.ndarray
    seen_humans: np.ndarray
    visible: np.ndarray
    lidar_seen_humans: np.ndarray | None = None
    lidar_visible: np.ndarray | None = None


def cast_rays(
    origins_W: np.ndarray,
    angles_rad: np.ndarray,
    max_range_m: float | np.ndarray,
    hallway: Hallway,
    humans_W: np.ndarray,
    radii_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """First hit along each ray.

    Args:
        origins_W: ``(R, 2)`` or ``(2,)`` [m] ray origins.
        angles_rad: ``(R,)`` world-frame ray directions [rad].
        max_range_m: range where rays end without a hit [m], one for all or ``(R,)``.
        hallway: walls and boxes.
        humans_W: ``(H, 2)`` [m] body centres.
        radii_m: ``(H,)`` [m] body radii.

    Returns:
        ``ranges (R,)`` [m] and ``hit_human (R,)`` int: index of the human hit first, or -1.
    """
    o = np.broadcast_to(np.asarray(origins_W, dtype=float), (len(angles_rad), 2))
    return _cast(o[:, 0], o[:, 1], np.cos(angles_rad), np.sin(angles_rad), max_range_m, hallway, humans_W, radii_m)


def _cast(
    ox: np.ndarray,
    oy: np.ndarray,
    c: np.ndarray,
    s: np.ndarray,
    max_range_m: float | np.ndarray,
    hallway: Hallway,
    humans_W: np.ndarray,
    radii_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``cast_rays`` with origins ``(ox, oy)`` and unit directions ``(c, s)`` given."""
    if hallway.straight:
        h = hallway.half_width_m
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t_wall = np.where(s > 0, (h - oy) / s, np.where(s < 0, (-h - oy) / s, np.inf))
        ranges = np.minimum(np.where(t_wall >= 0, t_wall, 0.0), max_range_m)
    else:
        ranges = np.minimum(hallway.ray_free_range(ox, oy, c, s), max_range_m)
    if len(hallway.boxes):
        ranges = np.minimum(ranges, _ray_boxes(ox, oy, c, s, hallway.boxes))
    hit = np.full(len(c), -1, dtype=np.int64)
    if len(humans_W):
        rx = humans_W[None, :, 0] - ox[:, None]
        ry = humans_W[None, :, 1] - oy[:, None]
        b = rx * c[:, None] + ry * s[:, None]
        disc = b * b - (rx * rx + ry * ry) + (radii_m * radii_m)[None, :]
        # Entry distance along the ray; 0 when the origin is inside the disc.
        t = np.where((disc >= 0) & (b >= 0), np.maximum(b - np.sqrt(np.maximum(disc, 0.0)), 0.0), np.inf)
        nearest = np.argmin(t, axis=1)
        t_h = t[np.arange(len(t)), nearest]
        closer = t_h < ranges
        ranges = np.where(closer, t_h, ranges)
        hit[closer] = nearest[closer]
    return ranges, hit


def _ray_boxes(ox: np.ndarray, oy: np.ndarray, c: np.ndarray, s: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Slab-method distance from each ray to the nearest box, ``(R,)`` (inf when missed)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_c = np.where(np.abs(c) > 1e-12, 1.0 / c, np.inf)[:, None]
        inv_s = np.where(np.abs(s) > 1e-12, 1.0 / s, np.inf)[:, None]
        tx1 = (boxes[None, :, 0] - ox[:, None]) * inv_c
        tx2 = (boxes[None, :, 2] - ox[:, None]) * inv_c
        ty1 = (boxes[None, :, 1] - oy[:, None]) * inv_s
        ty2 = (boxes[None, :, 3] - oy[:, None]) * inv_s
    t_near = np.maximum(np.fmin(tx1, tx2), np.fmin(ty1, ty2))
    t_far = np.minimum(np.fmax(tx1, tx2), np.fmax(ty1, ty2))
    hit = (t_far >= np.maximum(t_near, 0.0)) & np.isfinite(t_near)
    t = np.where(hit, np.maximum(t_near, 0.0), np.inf)
    result: np.ndarray = t.min(axis=1)
    return result


def _sector_x_extent(facing_rad: float, half_fov_rad: float, range_m: float) -> tuple[float, float]:
    """x-extent [m], relative to its apex, of a circular sector (a camera fan)."""
    a0, a1 = facing_rad - half_fov_rad, facing_rad + half_fov_rad
    angles = [a0, a1] + [k * np.pi for k in range(int(np.ceil(a0 / np.pi)), int(np.floor(a1 / np.pi)) + 1)]
    xs = [range_m * float(np.cos(a)) for a in angles] + [0.0]
    return min(xs), max(xs)


class _PolarTable:
    """Distance and bearing of grid cells from a point on a half-cell lattice.

    Entry ``[iy, ix]`` holds the distance [m] and the lidar bearing bin of the
    offset ``((ix - mx), (iy - my)) * res / 2``. A cell centre's offset from a
    lattice point is always a whole number of half cells, so the offsets of a
    grid window from any lattice point are a strided view of this table: the
    visibility grid then needs no trigonometry per tick. Sensor origins are
    rounded to the nearest lattice point (error <= res / (2 sqrt 2), about 1.8 cm at 5 cm cells).
    """

    def __init__(self, resolution_m: float, rows: int, half_cols: int, bins: int) -> None:
        self.half = 0.5 * resolution_m
        self.my = 2 * rows + 2
        self.mx = 2 * half_cols + 4
        oy = np.arange(-self.my, self.my + 1) * self.half
        ox = np.arange(-self.mx, self.mx + 1) * self.half
        dx, dy = np.meshgrid(ox, oy)
        self.dist = np.hypot(dx, dy).astype(np.float32)
        step = 2 * np.pi / bins
        self.bin = (np.rint(np.arctan2(dy, dx) / step).astype(np.int64) % bins).astype(np.int32)

    def window(self, grid_origin: tuple[float, float], origin_W: np.ndarray, rows: int, c0: int, c1: int) -> tuple[np.ndarray, np.ndarray]:
        """Views ``(rows, c1 - c0)`` of distance and bearing bin of cells from ``origin_W``."""
        qx = int(np.rint((origin_W[0] - grid_origin[0]) / self.half))
        qy = int(np.rint((origin_W[1] - grid_origin[1]) / self.half))
        # Cell centre offset in half cells: 2 * index + 1 - q.
        y0 = 1 - qy + self.my
        x0 = 2 * c0 + 1 - qx + self.mx
        ys = slice(y0, y0 + 2 * rows, 2)
        xs = slice(x0, x0 + 2 * (c1 - c0), 2)
        return self.dist[ys, xs], self.bin[ys, xs]


class SensorSuite:
    """The lidar and both cameras of one robot on one hallway.

    Args:
        hallway: walls, boxes and the grid the visibility map lives on.
        params: sensor geometry and noise.
        rng: generator for the noise.
    """

    def __init__(self, hallway: Hallway, params: SensorParams | None = None, rng: np.random.Generator | None = None) -> None:
        self.hallway = hallway
        self.params = params or SensorParams()
        self.rng = rng or np.random.default_rng(0)
        p = self.params
        self._lidar_step = 2 * np.pi / p.lidar_rays
        self._lidar_rel = np.arange(p.lidar_rays) * self._lidar_step
        self._cam_rel = np.linspace(-0.5 * p.camera_fov_rad, 0.5 * p.camera_fov_rad, p.camera_rays)
        self._reach_m = max(p.lidar_range_m, p.camera_range_m + p.camera_offset_m)
        rel = np.concatenate([self._lidar_rel, self._cam_rel, np.pi + self._cam_rel])
        self._rel_cos, self._rel_sin = np.cos(rel), np.sin(rel)
        self._max_ranges = np.concatenate(
            [np.full(p.lidar_rays, p.lidar_range_m), np.full(2 * p.camera_rays, p.camera_range_m)]
        )
        grid = hallway.grid
        half_cols = int(np.ceil(self._reach_m / grid.resolution_m)) + 2
        self._table = _PolarTable(grid.resolution_m, grid.rows, half_cols, p.lidar_rays)
        # Camera ray index for each lidar bearing bin relative to the camera's facing (-1: outside).
        rel = (np.arange(p.lidar_rays) * self._lidar_step + np.pi) % (2 * np.pi) - np.pi
        cam_step = p.camera_fov_rad / (p.camera_rays - 1)
        j = np.rint((rel + 0.5 * p.camera_fov_rad) / cam_step).astype(np.int64)
        self._cam_lookup = np.where((j >= 0) & (j < p.camera_rays), j, -1)

    def update(
        self,
        x_m: float,
        y_m: float,
        theta_rad: float,
        humans_W: np.ndarray,
        radii_m: np.ndarray,
        lidar_visibility: bool = False,
    ) -> SensorReading:
        """Cast every ray from the robot pose and build the visibility grid.

        Args:
            x_m: robot x [m].
            y_m: robot y [m].
            theta_rad: robot heading [rad].
            humans_W: ``(H, 2)`` [m] body centres (inf: absent).
            radii_m: ``(H,)`` [m] body radii.
            lidar_visibility: also return the lidar's own visibility grid
                (``SensorReading.lidar_visible``).
        """
        p = self.params
        grid = self.hallway.grid
        robot = np.array([x_m, y_m])
        # Only bodies that any ray can reach matter.
        if len(humans_W):
            near = np.flatnonzero(np.abs(humans_W[:, 0] - x_m) < self._reach_m + radii_m)
        else:
            near = np.zeros(0, dtype=np.int64)
        hx, hr = humans_W[near], radii_m[near]

        ct, st = float(np.cos(theta_rad)), float(np.sin(theta_rad))
        heading = np.array([ct, st])
        cams = (robot + p.camera_offset_m * heading, robot - p.camera_offset_m * heading)
        # All rays in one cast: lidar rays from the centre, then both camera fans;
        # directions are the fixed relative ones rotated by the heading.
        nl, nc = p.lidar_rays, p.camera_rays
        dir_c = ct * self._rel_cos - st * self._rel_sin
        dir_s = st * self._rel_cos + ct * self._rel_sin
        ox = np.repeat([x_m, cams[0][0], cams[1][0]], [nl, nc, nc])
        oy = np.repeat([y_m, cams[0][1], cams[1][1]], [nl, nc, nc])
        r_all, hits = _cast(ox, oy, dir_c, dir_s, self._max_ranges, self.hallway, hx, hr)
        r_lidar, r_cam = r_all[:nl], r_all[nl:]

        seen = np.zeros(len(humans_W), dtype=bool)
        seen[near[hits[hits >= 0]]] = True
        lidar_seen = np.zeros(len(humans_W), dtype=bool)
        lidar_seen[near[hits[:nl][hits[:nl] >= 0]]] = True

        ranges = r_lidar
        if p.range_noise_std_m > 0:
            ranges = np.maximum(ranges + self.rng.normal(0.0, p.range_noise_std_m, ranges.shape), 0.0)
        hit_mask = r_lidar < p.lidar_range_m - 1e-9
        laser = robot + ranges[hit_mask, None] * np.stack([dir_c[:nl][hit_mask], dir_s[:nl][hit_mask]], axis=1)

        visible = np.zeros((grid.rows, grid.cols), dtype=bool)
        half_cell = np.float32(0.5 * grid.resolution_m)
        k_theta = int(np.rint(theta_rad / self._lidar_step))
        reach = p.lidar_range_m
        self._mark(visible, robot, (-reach, reach), (r_lidar + half_cell).astype(np.float32), k_theta, None)
        lidar_visible = visible.copy() if lidar_visibility else None
        n = p.camera_rays
        for k, cam in enumerate(cams):
            r_ext = np.append(r_cam[k * n:(k + 1) * n] + half_cell, -np.inf).astype(np.float32)
            facing = k_theta + (p.lidar_rays // 2 if k else 0)
            extent = _sector_x_extent(theta_rad + (np.pi if k else 0.0), 0.5 * p.camera_fov_rad, p.camera_range_m)
            self._mark(visible, cam, extent, r_ext, facing, self._cam_lookup)
        return SensorReading(lidar_ranges_m=ranges, laser_W=laser, seen_humans=seen, visible=visible,
                             lidar_seen_humans=lidar_seen, lidar_visible=lidar_visible)

    def _mark(
        self,
        visible: np.ndarray,
        origin_W: np.ndarray,
        x_extent_m: tuple[float, float],
        ranges_m: np.ndarray,
        facing_bin: int,
        lookup: np.ndarray | None,
    ) -> None:
        """OR into ``visible`` the cells one sensor sees (centre within the range of its ray)."""
        grid = self.hallway.grid
        c0 = max(int(np.floor((origin_W[0] + x_extent_m[0] - grid.origin_x_m) / grid.resolution_m)) - 1, 0)
        c1 = min(int((origin_W[0] + x_extent_m[1] - grid.origin_x_m) / grid.resolution_m) + 2, grid.cols)
        if c1 <= c0:
            return
        dist, bearing = self._table.window((grid.origin_x_m, grid.origin_y_m), origin_W, grid.rows, c0, c1)
        rel = bearing - facing_bin
        if lookup is None:
            limit = np.take(ranges_m, rel, mode="wrap")
        else:
            limit = ranges_m[np.take(lookup, rel, mode="wrap")]
        visible[:, c0:c1] |= dist <= limit
