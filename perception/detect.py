"""People in one 2D laser scan: the returns the static map does not explain, clustered and classified.

A return is explained by the static map when it lies within ``static_tolerance_m``
of an occupied map cell (the map's Euclidean distance transform, computed once per
map). The rest are grouped into clusters: two returns closer than ``cluster_gap_m``
are in one cluster (the connected components of scipy's ``cKDTree`` pair graph). A
cluster is a person when its size and shape fit a body seen from one side: enough
returns, a width (its extent across the bearing) between ``min_width_m`` and
``max_width_m``, and not a straight segment (a flat face wider than a body's half
is an unmapped wall or box, not a person) and, where ``max_depth_ratio`` is set,
not much deeper along the bearing than it is wide (a wall seen edge-on). The body centre lies behind the
returns: a circle of ``person_radius_m`` fitted to them (Gauss-Newton from the
point ``person_radius_m`` beyond the nearest return along the cluster's bearing,
which it stays at when the fit has too few returns or lands in front of them),
so a body half hidden behind another is still put where it is. A detection
is ``partial`` when it has few returns or a nearer return just beyond one of its
edges (something in front hides part of the body): the tracker trusts it less.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from planner.state import GridSpec


@dataclass(frozen=True)
class DetectorParams:
    """Segmentation and classification of a scan.

    Attributes:
        static_tolerance_m: returns this close to an occupied map cell are the map [m].
        cluster_gap_m: returns closer than this are one cluster [m].
        min_points: fewest returns of a person.
        min_width_m: narrowest person cluster [m].
        max_width_m: widest person cluster [m] (a body's diameter plus noise).
        flat_ratio: a cluster wider than ``flat_min_width_m`` whose spread across its main
            axis is below this fraction of its spread along it is a flat face, not a body.
        flat_min_width_m: clusters narrower than this are never judged flat [m].
        person_radius_m: the body radius put behind the returns [m].
        edge_margin_m: a return this far (as arc length) beyond a cluster's edge ...
        edge_depth_m: ... and this much nearer than the cluster hides part of the body [m].
        partial_points: clusters with fewer returns are partial views too.
        max_depth_ratio: a cluster deeper along its bearing than this times its width across
            it is a surface seen edge-on (a wall at a grazing angle, whose returns are sparse
            enough to fall apart into small clusters), not a body: a body's visible arc is at
            most about half as deep as it is wide. ``inf``: off (the simulator, whose map
            holds every wall); the ROS path, whose map is accumulated from the scans and
            lags behind them at grazing angles, sets 1.5 (``drivers.ros.people``).
    """

    static_tolerance_m: float = 0.12
    cluster_gap_m: float = 0.2
    min_points: int = 2
    min_width_m: float = 0.02
    max_width_m: float = 0.8
    flat_ratio: float = 0.04
    flat_min_width_m: float = 0.3
    person_radius_m: float = 0.25
    edge_margin_m: float = 0.06
    edge_depth_m: float = 0.1
    partial_points: int = 4
    max_depth_ratio: float = math.inf


@dataclass(frozen=True)
class Detection:
    """A person found in one scan.

    Attributes:
        position_W: ``(2,)`` [m] estimated body centre.
        width_m: the cluster's extent across its bearing [m].
        points: how many returns the cluster has.
        partial: part of the body is hidden (a nearer return beyond an edge) or few returns.
    """

    position_W: np.ndarray
    width_m: float
    points: int
    partial: bool = False


@dataclass(frozen=True)
class ScanSegmentation:
    """One scan split into map returns, clusters and people.

    Attributes:
        static: ``(N,)`` bool, returns the static map explains.
        labels: ``(N,)`` cluster of each return, -1 for map returns.
        people: ``(C,)`` bool, which clusters are people.
        detections: the people, in cluster order.
    """

    static: np.ndarray
    labels: np.ndarray
    people: np.ndarray
    detections: tuple[Detection, ...]


class StaticMap:
    """Distance to the nearest occupied cell of one static map, computed once.

    Args:
        grid: the map's geometry.
        occupied: ``(rows, cols)`` bool occupied cells.
    """

    def __init__(self, grid: GridSpec, occupied: np.ndarray) -> None:
        self.grid = grid
        occ = np.asarray(occupied, dtype=bool)
        self.key = (grid, occ.shape, hash(np.packbits(occ).tobytes()))
        self.clearance_m = np.asarray(ndimage.distance_transform_edt(~occ, sampling=grid.resolution_m), dtype=float)

    def explains(self, points_W: np.ndarray, tolerance_m: float) -> np.ndarray:
        """``(N,)`` bool: points within ``tolerance_m`` of an occupied cell.

        Off the map, the map continues as its border cells (a hallway's walls go on past an
        open end): a point there is explained when the nearest border cell's clearance is
        within ``tolerance_m``.
        """
        pts = np.asarray(points_W, dtype=float).reshape(-1, 2)
        row, col = self.grid.world_to_cell(pts)
        row = np.clip(row, 0, self.grid.rows - 1)
        col = np.clip(col, 0, self.grid.cols - 1)
        out: np.ndarray = self.clearance_m[row, col] <= tolerance_m
        return out


def cluster(points_W: np.ndarray, gap_m: float) -> np.ndarray:
    """Cluster label ``(N,)`` of each point: connected components of the pairs closer than ``gap_m``."""
    pts = np.asarray(points_W, dtype=float).reshape(-1, 2)
    n = len(pts)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(pts).query_pairs(gap_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.asarray(labels, dtype=np.int64)


def _classify(pts: np.ndarray, sensor_W: np.ndarray, params: DetectorParams, others: np.ndarray) -> Detection | None:
    """The person a cluster of returns ``(K, 2)`` is, or None when its size or shape is no body's.

    ``others`` ``(M, 2)``: the scan's other returns (to tell whether something hides an edge).
    """
    if len(pts) < params.min_points:
        return None
    centroid = pts.mean(axis=0)
    ray = centroid - sensor_W
    dist = float(np.hypot(*ray))
    bearing = ray / dist if dist > 1e-9 else np.array([1.0, 0.0])
    across = pts @ np.array([-bearing[1], bearing[0]])
    width = float(across.max() - across.min())
    if not params.min_width_m <= width <= params.max_width_m:
        return None
    if math.isfinite(params.max_depth_ratio):
        along = pts @ bearing
        if float(along.max() - along.min()) > params.max_depth_ratio * width:
            return None
    if width >= params.flat_min_width_m and len(pts) >= 4:
        spread = np.linalg.svd(pts - centroid, compute_uv=False)
        if spread[1] < params.flat_ratio * spread[0]:
            return None
    nearest = float(np.min((pts - sensor_W) @ bearing))
    guess = sensor_W + bearing * (nearest + params.person_radius_m)
    centre = _fit_circle(pts, guess, params.person_radius_m)
    if centre is None or float((centre - sensor_W) @ bearing) < nearest:
        centre = guess
    partial = len(pts) < params.partial_points or _edge_hidden(pts, sensor_W, bearing, nearest, others, params)
    return Detection(position_W=centre, width_m=width, points=len(pts), partial=partial)


def _edge_hidden(
    pts: np.ndarray, sensor_W: np.ndarray, bearing: np.ndarray, nearest: float, others: np.ndarray,
    params: DetectorParams,
) -> bool:
    """Whether a return nearer than the cluster lies just beyond one of its angular edges."""
    if not len(others):
        return False
    base = float(np.arctan2(bearing[1], bearing[0]))

    def offsets(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rel = xy - sensor_W
        off = (np.arctan2(rel[:, 1], rel[:, 0]) - base + np.pi) % (2 * np.pi) - np.pi
        return off, np.hypot(rel[:, 0], rel[:, 1])

    own, _ = offsets(pts)
    off, rng = offsets(others)
    margin = params.edge_margin_m / max(nearest, 1e-6)
    beyond = ((off > own.max()) & (off <= own.max() + margin)) | ((off < own.min()) & (off >= own.min() - margin))
    return bool(np.any(beyond & (rng < nearest - params.edge_depth_m)))


def _fit_circle(pts: np.ndarray, guess: np.ndarray, radius_m: float, steps: int = 8) -> np.ndarray | None:
    """Centre ``(2,)`` of the circle of ``radius_m`` nearest the points (least squares), None without one.

    Gauss-Newton on ``sum (|p - c| - r)^2`` from ``guess``; None for fewer than 4 points,
    a singular step, or a centre farther than ``radius_m`` from the guess.
    """
    if len(pts) < 4:
        return None
    c = guess.astype(float).copy()
    for _ in range(steps):
        diff = c - pts
        dist = np.hypot(diff[:, 0], diff[:, 1])
        if np.any(dist < 1e-9):
            return None
        J = diff / dist[:, None]
        res = dist - radius_m
        JTJ = J.T @ J
        if abs(float(np.linalg.det(JTJ))) < 1e-12:
            return None
        step = np.linalg.solve(JTJ, -J.T @ res)
        c = c + step
        if float(np.hypot(*step)) < 1e-6:
            break
    if not np.all(np.isfinite(c)) or float(np.hypot(*(c - guess))) > radius_m:
        return None
    return c


def segment_scan(
    points_W: np.ndarray,
    sensor_W: np.ndarray,
    static_map: StaticMap,
    params: DetectorParams | None = None,
) -> ScanSegmentation:
    """Split a scan into map returns, clusters and the people among them.

    Args:
        points_W: ``(N, 2)`` [m] laser returns.
        sensor_W: ``(2,)`` [m] the scanner's position.
        static_map: the known map.
        params: detector settings (None: defaults).
    """
    p = params or DetectorParams()
    pts = np.asarray(points_W, dtype=float).reshape(-1, 2)
    sensor = np.asarray(sensor_W, dtype=float).reshape(2)
    static = static_map.explains(pts, p.static_tolerance_m)
    labels = np.full(len(pts), -1, dtype=np.int64)
    rest = np.flatnonzero(~static)
    labels[rest] = cluster(pts[rest], p.cluster_gap_m)
    count = int(labels.max()) + 1 if len(rest) else 0
    people = np.zeros(count, dtype=bool)
    found: list[Detection] = []
    order = np.argsort(labels[rest], kind="stable")
    bounds = np.searchsorted(labels[rest][order], np.arange(count + 1))
    for c in range(count):
        members = rest[order[bounds[c]:bounds[c + 1]]]
        others = np.delete(pts, members, axis=0)
        det = _classify(pts[members], sensor, p, others)
        if det is not None:
            people[c] = True
            found.append(det)
    return ScanSegmentation(static=static, labels=labels, people=people, detections=tuple(found))
