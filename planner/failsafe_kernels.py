"""Compiled loops of the fail-safe test (``planner.failsafe``), with the numpy/scipy reference beside each.

Two loops run every tick: the multi-source Dijkstra that turns the hidden-person
sources into a travel-distance field over the passable cells of a 0.1 m grid
(``geodesic_distance``), and the lookup of that field along every contingency
(``first_violation``). The reference of the first is scipy's
``scipy.sparse.csgraph.dijkstra`` on the same graph; of the second, the
vectorised numpy expression in ``planner.failsafe``. ``PEEKPASS_KERNELS=numpy``
selects the references (``planner.pair_kernels.fast``);
``tests/planner/test_failsafe.py`` checks both against each other.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from planner.pair_kernels import numba

#: Row and column offsets of the 8 neighbours of a cell, and whether each is diagonal.
_NEIGHBOURS = ((-1, -1, True), (-1, 0, False), (-1, 1, True), (0, -1, False),
               (0, 1, False), (1, -1, True), (1, 0, False), (1, 1, True))


def geodesic_distance_reference(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """Shortest 8-connected path length [m] from any source cell to every cell, scipy's Dijkstra.

    Args:
        passable: ``(rows, cols)`` bool, cells a path may enter (sources outside it are dropped).
        sources: ``(rows, cols)`` bool, cells at distance 0.
        step_m: length of a step to a side neighbour [m].
        diagonal_m: length of a step to a diagonal neighbour [m] (corners may be cut).
        cap_m: distances above this are not computed (inf).

    Returns:
        ``(rows, cols)`` float64, inf where no source is within ``cap_m`` (and on impassable cells).
    """
    rows, cols = passable.shape
    out = np.full((rows, cols), np.inf)
    start = np.flatnonzero((sources & passable).ravel())
    if start.size == 0:
        return out
    index = np.arange(rows * cols).reshape(rows, cols)
    heads, tails, weights = [], [], []
    for dr, dc, diagonal in _NEIGHBOURS:
        r_lo, r_hi = max(0, -dr), rows - max(0, dr)
        c_lo, c_hi = max(0, -dc), cols - max(0, dc)
        both = passable[r_lo:r_hi, c_lo:c_hi] & passable[r_lo + dr : r_hi + dr, c_lo + dc : c_hi + dc]
        heads.append(index[r_lo:r_hi, c_lo:c_hi][both])
        tails.append(index[r_lo + dr : r_hi + dr, c_lo + dc : c_hi + dc][both])
        weights.append(np.full(int(both.sum()), diagonal_m if diagonal else step_m))
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))), shape=(rows * cols, rows * cols)
    )
    dist = csgraph.dijkstra(graph, directed=True, indices=start, min_only=True, limit=cap_m)
    out = np.asarray(dist, dtype=float).reshape(rows, cols)
    out[~passable] = np.inf
    return out


if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _push(heap_d, heap_i, size, d, i):  # type: ignore[no-untyped-def]
        k = size
        heap_d[k] = d
        heap_i[k] = i
        while k > 0:
            parent = (k - 1) >> 1
            if heap_d[parent] <= heap_d[k]:
                break
            heap_d[parent], heap_d[k] = heap_d[k], heap_d[parent]
            heap_i[parent], heap_i[k] = heap_i[k], heap_i[parent]
            k = parent
        return size + 1

    @numba.njit(cache=True, nogil=True)
    def _pop(heap_d, heap_i, size):  # type: ignore[no-untyped-def]
        d, i = heap_d[0], heap_i[0]
        size -= 1
        heap_d[0], heap_i[0] = heap_d[size], heap_i[size]
        k = 0
        while True:
            left = 2 * k + 1
            if left >= size:
                break
            child = left
            if left + 1 < size and heap_d[left + 1] < heap_d[left]:
                child = left + 1
            if heap_d[k] <= heap_d[child]:
                break
            heap_d[child], heap_d[k] = heap_d[k], heap_d[child]
            heap_i[child], heap_i[k] = heap_i[k], heap_i[child]
            k = child
        return d, i, size

    @numba.njit(cache=True, nogil=True)
    def _geodesic_compiled(passable, sources, step_m, diagonal_m, cap_m):  # type: ignore[no-untyped-def]
        rows, cols = passable.shape
        dist = np.full((rows, cols), np.inf)
        n = rows * cols
        heap_d = np.empty(9 * n + 1)
        heap_i = np.empty(9 * n + 1, dtype=np.int64)
        size = 0
        for r in range(rows):
            for c in range(cols):
                if sources[r, c] and passable[r, c]:
                    dist[r, c] = 0.0
                    size = _push(heap_d, heap_i, size, 0.0, r * cols + c)
        dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
        dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
        w = np.array([diagonal_m, step_m, diagonal_m, step_m, step_m, diagonal_m, step_m, diagonal_m])
        while size > 0:
            d, i, size = _pop(heap_d, heap_i, size)
            r, c = i // cols, i % cols
            if d > dist[r, c]:
                continue  # a stale entry
            for k in range(8):
                rr, cc = r + dr[k], c + dc[k]
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols or not passable[rr, cc]:
                    continue
                nd = d + w[k]
                if nd < dist[rr, cc] and nd <= cap_m:
                    dist[rr, cc] = nd
                    size = _push(heap_d, heap_i, size, nd, rr * cols + cc)
        return dist

    @numba.njit(cache=True, nogil=True)
    def _first_violation_compiled(xy, t_s, stop, time_grid, ox, oy, res, clear_grid, cx, cy, cres,  # type: ignore[no-untyped-def]
                                  clear_min_m, inv_speed):
        m = xy.shape[0]
        rows, cols = time_grid.shape
        crows, ccols = clear_grid.shape
        out = np.full(m, -1, dtype=np.int64)
        margin = np.full(m, np.inf)
        for a in range(m):
            for j in range(stop[a] + 1):
                x, y = xy[a, j, 0], xy[a, j, 1]
                col = int(np.floor((x - ox) / res))
                row = int(np.floor((y - oy) / res))
                tt = 0.0
                if 0 <= row < rows and 0 <= col < cols:
                    tt = time_grid[row, col]
                if j < stop[a]:
                    ddx, ddy = xy[a, j + 1, 0] - x, xy[a, j + 1, 1] - y
                    need = t_s[j + 1] + np.sqrt(ddx * ddx + ddy * ddy) * inv_speed
                else:
                    need = t_s[j]
                gap = tt - need
                if gap < margin[a]:
                    margin[a] = gap
                ccol = int(np.floor((x - cx) / cres))
                crow = int(np.floor((y - cy) / cres))
                wall = False
                if 0 <= crow < crows and 0 <= ccol < ccols:
                    wall = clear_grid[crow, ccol] <= clear_min_m
                if (gap <= 0.0 or wall) and out[a] < 0:
                    out[a] = j
        return out, margin


def geodesic_distance(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """``geodesic_distance_reference``'s distances, by a compiled Dijkstra on the fast path."""
    from planner import pair_kernels

    if numba is None or not pair_kernels.fast():
        return geodesic_distance_reference(passable, sources, step_m, diagonal_m, cap_m)
    dist: np.ndarray = _geodesic_compiled(
        np.ascontiguousarray(passable, dtype=np.bool_), np.ascontiguousarray(sources, dtype=np.bool_),
        float(step_m), float(diagonal_m), float(cap_m),
    )
    return dist


def first_violation_compiled(
    xy: np.ndarray, t_s: np.ndarray, stop: np.ndarray, time_grid: np.ndarray, origin: tuple[float, float, float],
    clear_grid: np.ndarray, clear_origin: tuple[float, float, float], clear_min_m: float, inv_speed: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The compiled form of ``planner.failsafe._first_violation_numpy`` (same arguments, same values)."""
    out, margin = _first_violation_compiled(
        np.ascontiguousarray(xy, dtype=np.float64), np.ascontiguousarray(t_s, dtype=np.float64),
        np.ascontiguousarray(stop, dtype=np.int64), time_grid, origin[0], origin[1], origin[2],
        clear_grid, clear_origin[0], clear_origin[1], clear_origin[2], float(clear_min_m), float(inv_speed),
    )
    return out, margin


def warm_up() -> None:
    """Compile (or load from numba's cache) both loops now, not in the first tick."""
    if numba is None:
        return
    layer = np.ones((3, 3), dtype=bool)
    _geodesic_compiled(layer, np.eye(3, dtype=bool), 0.1, 0.14, 1.0)
    grid = np.zeros((3, 3))
    first_violation_compiled(np.zeros((1, 2, 2)), np.zeros(2), np.zeros(1, dtype=np.int64), grid, (0.0, 0.0, 1.0),
                             grid, (0.0, 0.0, 1.0), 0.0, 1.0)
