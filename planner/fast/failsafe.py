"""Compiled loops of ``planner.failsafe``, with the numpy/scipy references beside them there.

Two calls run every planning tick. ``travel_time_layers`` builds the whole
travel-time field: the hidden-person sources and passable cells of the coarse
grid from the map's cells (``coarse_layers``; reference:
``planner.failsafe.coarse_layers_reference``, scipy's exact distance
transform), then the multi-source shortest paths that turn the sources into a
travel-distance field over the passable cells of a 0.1 m grid
(``geodesic_distance``: row sweeps to Dijkstra's fixed point, a compiled
Dijkstra where they do not settle; reference: scipy's
``scipy.sparse.csgraph.dijkstra`` on the same graph). ``assess`` runs the
contingencies (``contingency``), the lookup of that field along every
contingency with the exact wall check of each row's swept segment against the
occupied cells' squares (``first_violation``, its wall part alone
``wall_hits``) and the speed bound (``speed_bound``); references: the
vectorised numpy expressions in ``planner.failsafe``, ``wall_hits_reference``,
``speed_bound_mps_reference``. ``tests/planner/test_failsafe.py`` checks each
against its reference.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba
from planner.fast.mapping import _disc_mask

#: Rounds of raster sweeps before ``geodesic_distance`` gives up on them for Dijkstra: a round
#: settles every path that turns back against the scan order at most once per round.
SWEEP_ROUNDS = 8

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _coarse_layers_compiled(blocked, free, border, pad, block, threshold2):  # type: ignore[no-untyped-def]
        prow, pcol = blocked.shape
        rows, cols = free.shape
        big = prow + pcol + 1
        # Each cell's distance to the nearest blocked cell of its column [cells].
        gap = np.empty((prow, pcol), dtype=np.int32)
        last = np.full(pcol, -big, dtype=np.int32)
        for i in range(prow):
            for j in range(pcol):
                if blocked[i, j]:
                    last[j] = i
                gap[i, j] = i - last[j]
        last[:] = 2 * big
        for i in range(prow - 1, -1, -1):
            for j in range(pcol):
                if blocked[i, j]:
                    last[j] = i
                if last[j] - i < gap[i, j]:
                    gap[i, j] = last[j] - i
        reach = int(np.floor(np.sqrt(threshold2)))
        sources = np.zeros((rows // block, cols // block), dtype=np.bool_)
        passable = np.zeros((rows // block, cols // block), dtype=np.bool_)
        for i in range(rows):
            for j in range(cols):
                ci, cj = i // block, j // block
                if free[i, j]:
                    passable[ci, cj] = True
                if sources[ci, cj]:
                    continue
                if border[i, j] and free[i, j]:
                    sources[ci, cj] = True
                    continue
                ok = True
                for step in range(2 * reach + 1):  # nearest columns first: most cells fail at once
                    dj = (step + 1) // 2 if step % 2 else -(step // 2)
                    jj = j + pad + dj
                    if jj < 0 or jj >= pcol:
                        continue
                    g = gap[i + pad, jj]
                    if g < big and g * g + dj * dj <= threshold2:
                        ok = False
                        break
                if ok:
                    sources[ci, cj] = True
        return sources, passable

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
        dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
        dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
        for r in range(rows):
            for c in range(cols):
                if sources[r, c] and passable[r, c]:
                    dist[r, c] = 0.0
        for r in range(rows):
            for c in range(cols):
                if dist[r, c] != 0.0:
                    continue
                # Only sources with a passable neighbour that is not a source relax anything.
                edge = False
                for k in range(8):
                    rr, cc = r + dr[k], c + dc[k]
                    if 0 <= rr < rows and 0 <= cc < cols and passable[rr, cc] and dist[rr, cc] != 0.0:
                        edge = True
                        break
                if edge:
                    size = _push(heap_d, heap_i, size, 0.0, r * cols + c)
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
    def _sweep_row(dist, passable, r, prev, step_m, diagonal_m, cap_m):  # type: ignore[no-untyped-def]
        """Relax row ``r`` from row ``prev`` (its three neighbours there; none when ``prev < 0``),
        then along the row both ways; whether any distance dropped."""
        cols = passable.shape[1]
        changed = False
        for c in range(cols if prev >= 0 else 0):
            if not passable[r, c]:
                continue
            d = dist[r, c]
            if c > 0 and passable[prev, c - 1]:
                nd = dist[prev, c - 1] + diagonal_m
                if nd < d and nd <= cap_m:
                    d = nd
            if passable[prev, c]:
                nd = dist[prev, c] + step_m
                if nd < d and nd <= cap_m:
                    d = nd
            if c + 1 < cols and passable[prev, c + 1]:
                nd = dist[prev, c + 1] + diagonal_m
                if nd < d and nd <= cap_m:
                    d = nd
            if d < dist[r, c]:
                dist[r, c] = d
                changed = True
        for c in range(1, cols):
            if passable[r, c] and passable[r, c - 1]:
                nd = dist[r, c - 1] + step_m
                if nd < dist[r, c] and nd <= cap_m:
                    dist[r, c] = nd
                    changed = True
        for c in range(cols - 2, -1, -1):
            if passable[r, c] and passable[r, c + 1]:
                nd = dist[r, c + 1] + step_m
                if nd < dist[r, c] and nd <= cap_m:
                    dist[r, c] = nd
                    changed = True
        return changed

    @numba.njit(cache=True, nogil=True)
    def _geodesic_sweeps(passable, sources, step_m, diagonal_m, cap_m, max_rounds):  # type: ignore[no-untyped-def]
        """The capped distances by sweeps, row by row down then up (each row relaxed from the row
        before it, then along itself both ways), until a round changes nothing: the fixed point
        of Dijkstra (``d(v) = min_u d(u) + w(u, v)``, kept only up to the cap), the same sums
        along the same paths. A round (a pass down and a pass up) settles every path that turns
        between going down and going up at most once. ``(dist, converged)``; not converged
        after ``max_rounds`` rounds (a maze), the caller runs Dijkstra instead."""
        rows, cols = passable.shape
        dist = np.full((rows, cols), np.inf)
        for r in range(rows):
            for c in range(cols):
                if sources[r, c] and passable[r, c]:
                    dist[r, c] = 0.0
        # The first row along itself (it has no row before it in the first pass).
        _sweep_row(dist, passable, 0, -1, step_m, diagonal_m, cap_m)
        # A pass down leaves every edge from a row to the next one and along every row relaxed,
        # a pass up every edge to the row before; so once a pass after the first changes
        # nothing, the edges of both directions are relaxed: the fixed point.
        for k in range(2 * max_rounds):
            changed = False
            if k % 2 == 0:
                for r in range(1, rows):
                    changed |= _sweep_row(dist, passable, r, r - 1, step_m, diagonal_m, cap_m)
            else:
                for r in range(rows - 2, -1, -1):
                    changed |= _sweep_row(dist, passable, r, r + 1, step_m, diagonal_m, cap_m)
            if not changed and k > 0:
                return dist, True
        return dist, False

    @numba.njit(cache=True, nogil=True)
    def _field_compiled(occupied, visible, r0, r1, c0, c1, pad, ox, oy, res, px, py, radius, block, threshold2,  # type: ignore[no-untyped-def]
                        er, ec, step_m, diagonal_m, cap_m, offset_m, contact_m, speed_mps, max_rounds):
        map_rows, map_cols = occupied.shape
        prow, pcol = r1 - r0 + 2 * pad, c1 - c0 + 2 * pad
        # The window's cells no hidden body may overlap (occupied, seen; off the map: neither),
        # ``pad`` cells beyond it on every side, then the tracked bodies.
        blocked = np.zeros((prow, pcol), dtype=np.bool_)
        free = np.ones((r1 - r0, c1 - c0), dtype=np.bool_)
        border = np.zeros((r1 - r0, c1 - c0), dtype=np.bool_)
        for i in range(prow):
            r = r0 - pad + i
            if r < 0 or r >= map_rows:
                continue
            for j in range(pcol):
                c = c0 - pad + j
                if 0 <= c < map_cols and (occupied[r, c] or visible[r, c]):
                    blocked[i, j] = True
        if px.size:
            xs = np.empty(pcol)
            ys = np.empty(prow)
            for j in range(pcol):
                xs[j] = (ox + (c0 - pad) * res) + (j + 0.5) * res
            for i in range(prow):
                ys[i] = (oy + (r0 - pad) * res) + (i + 0.5) * res
            _disc_mask(xs, ys, px, py, radius, blocked)
        for i in range(r1 - r0):
            r = r0 + i
            for j in range(c1 - c0):
                c = c0 + j
                on_map = 0 <= r < map_rows and 0 <= c < map_cols
                if on_map and occupied[r, c]:
                    free[i, j] = False
                edge = r <= 0 or r >= map_rows - 1 or c <= 0 or c >= map_cols - 1
                border[i, j] = edge and not (on_map and visible[r, c])
        sources, passable = _coarse_layers_compiled(blocked, free, border, pad, block, threshold2)
        rows, cols = sources.shape
        for k in range(er.size):
            if 0 <= er[k] < rows and 0 <= ec[k] < cols:
                sources[er[k], ec[k]] = True
                passable[er[k], ec[k]] = True
        dist, converged = _geodesic_sweeps(passable, sources, step_m, diagonal_m, cap_m, max_rounds)
        if not converged:
            dist = _geodesic_compiled(passable, sources, step_m, diagonal_m, cap_m)
        time_s = np.empty((rows, cols))
        for r in range(rows):
            for c in range(cols):
                time_s[r, c] = max(0.0, dist[r, c] - offset_m - contact_m) / speed_mps
                sources[r, c] = sources[r, c] and passable[r, c]
        return time_s, sources

    @numba.njit(cache=True, nogil=True)
    def _contingency_compiled(starts, firsts, hold_steps, k, substeps, tau, brake_step, turn_step):  # type: ignore[no-untyped-def]
        m, p_count = starts.shape[0], hold_steps.shape[0]
        out = np.empty((m, p_count, k, 5))
        stop = np.zeros((m, p_count), dtype=np.int64)
        for a in range(m):
            for p in range(p_count):
                # The tick: the chord from the start to the first step, all five columns interpolated.
                for j in range(substeps):
                    f = j / substeps
                    for c in range(5):
                        out[a, p, j, c] = starts[a, c] + f * (firsts[a, c] - starts[a, c])
                x, y, th, v, w = firsts[a, 0], firsts[a, 1], firsts[a, 2], firsts[a, 3], firsts[a, 4]
                # The held command: exact arcs.
                hold = hold_steps[p]
                for h in range(hold):
                    t = h * tau
                    row = substeps + h
                    if abs(w) < 1e-9:
                        out[a, p, row, 0] = x + v * np.cos(th) * t
                        out[a, p, row, 1] = y + v * np.sin(th) * t
                    else:
                        out[a, p, row, 0] = x + v / w * (np.sin(th + w * t) - np.sin(th))
                        out[a, p, row, 1] = y - v / w * (np.cos(th + w * t) - np.cos(th))
                    out[a, p, row, 2] = th + w * t
                    out[a, p, row, 3] = v
                    out[a, p, row, 4] = w
                t = hold * tau
                if abs(w) < 1e-9:
                    bx, by = x + v * np.cos(th) * t, y + v * np.sin(th) * t
                else:
                    bx = x + v / w * (np.sin(th + w * t) - np.sin(th))
                    by = y - v / w * (np.cos(th + w * t) - np.cos(th))
                bth = th + w * t
                # Braking: v to 0 and omega to 0 at their limits, midpoint rule.
                base = substeps + hold
                out[a, p, base, 0], out[a, p, base, 1], out[a, p, base, 2] = bx, by, bth
                out[a, p, base, 3], out[a, p, base, 4] = v, w
                cx, cy, cth, cv, cw = bx, by, bth, v, w
                for j in range(1, k - base):
                    nv = max(0.0, v - brake_step * j)
                    nw = max(0.0, w - turn_step * j) if w >= 0.0 else min(0.0, w + turn_step * j)
                    nth = cth + 0.5 * (cw + nw) * tau
                    mid = 0.5 * (cth + nth)
                    ds = 0.5 * (cv + nv) * tau
                    if ds != 0.0:  # at rest: x + 0 * cos(...) is x
                        cx = cx + ds * np.cos(mid)
                        cy = cy + ds * np.sin(mid)
                    cth, cv, cw = nth, nv, nw
                    row = base + j
                    out[a, p, row, 0], out[a, p, row, 1], out[a, p, row, 2] = cx, cy, cth
                    out[a, p, row, 3], out[a, p, row, 4] = cv, cw
                last = -1
                for j in range(k):
                    if abs(out[a, p, j, 3]) > 0.0:
                        last = j
                stop[a, p] = min(last + 1, k - 1) if last >= 0 else 0
        return out, stop

    @numba.njit(cache=True, nogil=True)
    def _box_distance(x, y, x0, y0, size):  # type: ignore[no-untyped-def]
        dx = max(x0 - x, 0.0, x - (x0 + size))
        dy = max(y0 - y, 0.0, y - (y0 + size))
        return np.sqrt(dx * dx + dy * dy)

    @numba.njit(cache=True, nogil=True)
    def _segment_distance(px, py, ax, ay, bx, by):  # type: ignore[no-untyped-def]
        ux, uy = bx - ax, by - ay
        length2 = ux * ux + uy * uy
        t = 0.0
        if length2 > 0.0:
            t = min(1.0, max(0.0, ((px - ax) * ux + (py - ay) * uy) / length2))
        dx, dy = ax + t * ux - px, ay + t * uy - py
        return np.sqrt(dx * dx + dy * dy)

    @numba.njit(cache=True, nogil=True)
    def _meets_wall(ax, ay, bx, by, step, need, clear_grid, edge_start, edge_cols, cx, cy, cres):  # type: ignore[no-untyped-def]
        """Whether the segment ``a -> b`` (length ``step``), swept by a disc of radius ``need``,
        meets an occupied cell's square (``planner.failsafe.wall_hits_reference``, which looks at
        every occupied square; ``edge_start``/``edge_cols`` list, row by row, the columns of those
        with a free side neighbour: ``MapClearance.edge_start``, ``MapClearance.edge_cols``).

        Only the edge squares and the square ``a`` lies in are looked at: ``a`` in an occupied
        square meets it; otherwise every point of the occupied squares' union nearest to ``a`` or
        to the segment lies on an edge square (a square whose side neighbours are all occupied
        is covered round its boundary by theirs), so an edge square is as near as any, and a
        segment that enters an occupied square crosses an edge square first, no longer than
        ``step`` from ``a``."""
        rows, cols = clear_grid.shape
        col = int(np.floor((ax - cx) / cres))
        row = int(np.floor((ay - cy) / cres))
        if 0 <= row < rows and 0 <= col < cols:
            # Every square is at least the centres' clearance less a cell diagonal from a.
            if clear_grid[row, col] - np.sqrt(2.0) * cres - step > need:
                return False
            if clear_grid[row, col] == 0.0:
                return True  # a is in an occupied square (the transform is 0 exactly there)
        reach = need + step
        r0 = max(0, int(np.floor((ay - reach - cy) / cres)))
        r1 = min(rows - 1, int(np.floor((ay + reach - cy) / cres)))
        c0 = max(0, int(np.floor((ax - reach - cx) / cres)))
        c1 = min(cols - 1, int(np.floor((ax + reach - cx) / cres)))
        for i in range(r0, r1 + 1):
            y0 = cy + i * cres
            lo, hi = edge_start[i], edge_start[i + 1]
            for e in range(lo + np.searchsorted(edge_cols[lo:hi], c0), hi):
                k = edge_cols[e]
                if k > c1:
                    break
                x0 = cx + k * cres
                d0 = _box_distance(ax, ay, x0, y0, cres)
                if d0 <= need or step >= d0:
                    return True
                if d0 > need + step:
                    continue
                # Two convex sets apart: their distance is at a vertex of one of them.
                d = min(d0, _box_distance(bx, by, x0, y0, cres))
                d = min(d, _segment_distance(x0, y0, ax, ay, bx, by))
                d = min(d, _segment_distance(x0 + cres, y0, ax, ay, bx, by))
                d = min(d, _segment_distance(x0, y0 + cres, ax, ay, bx, by))
                d = min(d, _segment_distance(x0 + cres, y0 + cres, ax, ay, bx, by))
                if d <= need:
                    return True
        return False

    @numba.njit(cache=True, nogil=True)
    def _wall_hits_compiled(a, b, need, clear_grid, edge_start, edge_cols, cx, cy, cres):  # type: ignore[no-untyped-def]
        out = np.zeros(a.shape[0], dtype=np.bool_)
        for i in range(a.shape[0]):
            dx, dy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
            out[i] = _meets_wall(a[i, 0], a[i, 1], b[i, 0], b[i, 1], np.sqrt(dx * dx + dy * dy), need[i],
                                 clear_grid, edge_start, edge_cols, cx, cy, cres)
        return out

    @numba.njit(cache=True, nogil=True)
    def _first_violation_compiled(states, t_s, stop, time_grid, ox, oy, res, clear_grid, edge_start, edge_cols,  # type: ignore[no-untyped-def]
                                  cx, cy, cres, radius_m, inv_speed):
        m = states.shape[0]
        rows, cols = time_grid.shape
        c_rows, c_cols = clear_grid.shape
        out = np.full(m, -1, dtype=np.int64)
        margin = np.full(m, np.inf)
        for a in range(m):
            for j in range(stop[a] + 1):
                x, y = states[a, j, 0], states[a, j, 1]
                col = int(np.floor((x - ox) / res))
                row = int(np.floor((y - oy) / res))
                tt = 0.0
                if 0 <= row < rows and 0 <= col < cols:
                    tt = time_grid[row, col]
                step = 0.0
                bx, by = x, y
                if j < stop[a]:
                    bx, by = states[a, j + 1, 0], states[a, j + 1, 1]
                    ddx, ddy = bx - x, by - y
                    step = np.sqrt(ddx * ddx + ddy * ddy)
                    need = t_s[j + 1] + step * inv_speed
                else:
                    need = t_s[j]
                gap = tt - need
                if stop[a] == 0:
                    gap = np.inf  # never moves: at rest throughout
                if gap < margin[a]:
                    margin[a] = gap
                if out[a] >= 0:
                    continue
                if gap <= 0.0:
                    out[a] = j
                    continue
                # The arc's bulge is at most half the chord (turns up to pi); a row far from every
                # wall even with the whole chord added passes without it (the same answer).
                wall_need = radius_m[a]
                if j < stop[a]:
                    col_c = int(np.floor((x - cx) / cres))
                    row_c = int(np.floor((y - cy) / cres))
                    if (0 <= row_c < c_rows and 0 <= col_c < c_cols
                            and clear_grid[row_c, col_c] - np.sqrt(2.0) * cres - step > radius_m[a] + step):
                        continue
                    turn = min(abs(states[a, j + 1, 2] - states[a, j, 2]), np.pi)
                    wall_need = radius_m[a] + 0.5 * step * np.tan(0.25 * turn)
                if _meets_wall(x, y, bx, by, step, wall_need, clear_grid, edge_start, edge_cols, cx, cy, cres):
                    out[a] = j
        return out, margin


    @numba.njit(cache=True, nogil=True)
    def _speed_bound_compiled(x, y, th, w, levels_v, tick_s, hold_steps, k, substeps, tau, brake_step, turn_step,  # type: ignore[no-untyped-def]
                              t_s, time_grid, ox, oy, res, inv_speed):
        n = levels_v.shape[0]
        starts = np.empty((n, 5))
        firsts = np.empty((n, 5))
        th_t = th + w * tick_s
        for i in range(n):
            v = levels_v[i]
            starts[i, 0], starts[i, 1], starts[i, 2], starts[i, 3], starts[i, 4] = x, y, th, v, w
            # One tick of the constant (v, omega) arc (planner.failsafe._arc's step).
            if abs(w) < 1e-9:
                firsts[i, 0] = x + v * np.cos(th) * tick_s
                firsts[i, 1] = y + v * np.sin(th) * tick_s
            else:
                firsts[i, 0] = x + v / w * (np.sin(th_t) - np.sin(th))
                firsts[i, 1] = y - v / w * (np.cos(th_t) - np.cos(th))
            firsts[i, 2], firsts[i, 3], firsts[i, 4] = th_t, v, w
        out, stop = _contingency_compiled(starts, firsts, hold_steps, k, substeps, tau, brake_step, turn_step)
        rows, cols = time_grid.shape
        best = 0.0
        for i in range(n):
            ok = True
            for p in range(hold_steps.shape[0]):
                last = stop[i, p]
                if last == 0:
                    continue  # never moves: at rest throughout
                for j in range(last + 1):
                    px, py = out[i, p, j, 0], out[i, p, j, 1]
                    col = int(np.floor((px - ox) / res))
                    row = int(np.floor((py - oy) / res))
                    tt = 0.0
                    if 0 <= row < rows and 0 <= col < cols:
                        tt = time_grid[row, col]
                    if j < last:
                        ddx, ddy = out[i, p, j + 1, 0] - px, out[i, p, j + 1, 1] - py
                        need = t_s[j + 1] + np.sqrt(ddx * ddx + ddy * ddy) * inv_speed
                    else:
                        need = t_s[j]
                    if tt - need <= 0.0:
                        ok = False
                        break
                if not ok:
                    break
            if ok and levels_v[i] > best:
                best = levels_v[i]
        return best


    @numba.njit(cache=True, nogil=True)
    def _assess_compiled(starts, firsts, hold_steps, k, substeps, tau, brake_step, turn_step, t_s,  # type: ignore[no-untyped-def]
                         time_grid, ox, oy, res, clear_grid, edge_start, edge_cols, cx, cy, cres, radius_m, inv_speed,
                         robot, levels_v, tick_s, k_levels, t_levels):
        out, stop = _contingency_compiled(starts, firsts, hold_steps, k, substeps, tau, brake_step, turn_step)
        m, p_count = stop.shape
        path_radius = np.empty(m * p_count)
        for a in range(m):
            for p in range(p_count):
                path_radius[a * p_count + p] = radius_m[a]
        first, margin = _first_violation_compiled(
            out.reshape(m * p_count, k, 5), t_s, stop.reshape(m * p_count), time_grid, ox, oy, res, clear_grid,
            edge_start, edge_cols, cx, cy, cres, path_radius, inv_speed,
        )
        first = first.reshape(m, p_count)
        admissible = np.ones(m, dtype=np.bool_)
        least = np.full(m, np.inf)
        for a in range(m):
            for p in range(p_count):
                if first[a, p] >= 0:
                    admissible[a] = False
                least[a] = min(least[a], margin[a * p_count + p])
        v_bound = _speed_bound_compiled(robot[0], robot[1], robot[2], robot[3], levels_v, tick_s, hold_steps, k_levels,
                                        substeps, tau, brake_step, turn_step, t_levels, time_grid, ox, oy, res, inv_speed)
        return out, stop, admissible, first, least, v_bound


def geodesic_distance(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """``planner.failsafe.geodesic_distance_reference``'s distances: raster sweeps to the fixed
    point (a few rounds in hallways and rooms), a compiled Dijkstra where they do not settle
    within ``SWEEP_ROUNDS`` rounds."""
    passable = np.ascontiguousarray(passable, dtype=np.bool_)
    sources = np.ascontiguousarray(sources, dtype=np.bool_)
    dist, converged = _geodesic_sweeps(passable, sources, float(step_m), float(diagonal_m), float(cap_m), SWEEP_ROUNDS)
    if not converged:
        dist = _geodesic_compiled(passable, sources, float(step_m), float(diagonal_m), float(cap_m))
    out: np.ndarray = dist
    return out


def geodesic_distance_dijkstra(
    passable: np.ndarray, sources: np.ndarray, step_m: float, diagonal_m: float, cap_m: float
) -> np.ndarray:
    """The compiled Dijkstra alone (``geodesic_distance``'s fallback; for the equality tests)."""
    dist: np.ndarray = _geodesic_compiled(
        np.ascontiguousarray(passable, dtype=np.bool_), np.ascontiguousarray(sources, dtype=np.bool_),
        float(step_m), float(diagonal_m), float(cap_m),
    )
    return dist


def travel_time_layers(
    occupied: np.ndarray, visible: np.ndarray, window: tuple[int, int, int, int], pad: int,
    map_origin: tuple[float, float, float], centre_W: np.ndarray, radius_m: np.ndarray, block: int,
    threshold2: float, emerged: tuple[np.ndarray, np.ndarray], steps_m: tuple[float, float], cap_m: float,
    offset_m: float, contact_m: float, speed_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The whole of ``planner.failsafe.travel_time_field`` after its window, in one compiled call:
    the window's blocked, free and border cells, the tracked bodies, ``coarse_layers``, the
    emerged humans, ``geodesic_distance`` and the times. ``(time_s, sources)`` on the coarse grid.

    Args:
        occupied, visible: ``(rows, cols)`` bool, the map's layers.
        window: ``(r0, r1, c0, c1)`` the fine cells of the window (may reach past the map).
        pad: fine cells beyond the window the source test looks at.
        map_origin: ``(x0, y0, resolution)`` of the map.
        centre_W, radius_m: ``(K, 2)`` and ``(K,)`` the tracked bodies [m].
        block: fine cells per coarse cell along each axis.
        threshold2: the source test's squared distance [cells^2].
        emerged: ``(rows, cols)`` coarse cells of the humans just seen.
        steps_m: the grid's side and diagonal steps [m].
        cap_m, offset_m, contact_m, speed_mps: the distance cap, the offset, the contact distance
            and the speed bound of the times.
    """
    r0, r1, c0, c1 = window
    centres = np.asarray(centre_W, dtype=np.float64).reshape(-1, 2)
    time_s, sources = _field_compiled(
        np.ascontiguousarray(occupied, dtype=np.bool_), np.ascontiguousarray(visible, dtype=np.bool_),
        int(r0), int(r1), int(c0), int(c1), int(pad), float(map_origin[0]), float(map_origin[1]), float(map_origin[2]),
        np.ascontiguousarray(centres[:, 0]), np.ascontiguousarray(centres[:, 1]),
        np.ascontiguousarray(radius_m, dtype=np.float64), int(block), float(threshold2),
        np.ascontiguousarray(emerged[0], dtype=np.int64), np.ascontiguousarray(emerged[1], dtype=np.int64),
        float(steps_m[0]), float(steps_m[1]), float(cap_m), float(offset_m), float(contact_m), float(speed_mps),
        SWEEP_ROUNDS,
    )
    return time_s, sources


def coarse_layers(
    blocked: np.ndarray, free: np.ndarray, border: np.ndarray, pad: int, block: int, threshold2: float
) -> tuple[np.ndarray, np.ndarray]:
    """``planner.failsafe.coarse_layers_reference``'s layers, by one compiled pass (a column scan
    for the nearest blocked cell, then the cells of each row within reach)."""
    sources, passable = _coarse_layers_compiled(
        np.ascontiguousarray(blocked, dtype=np.bool_), np.ascontiguousarray(free, dtype=np.bool_),
        np.ascontiguousarray(border, dtype=np.bool_), int(pad), int(block), float(threshold2),
    )
    return sources, passable


def contingency(
    starts: np.ndarray, firsts: np.ndarray, hold_steps: np.ndarray, k: int, substeps: int, tau_s: float,
    brake_step_mps: float, turn_step_radps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The compiled form of ``planner.failsafe._contingency_numpy``: ``(states, stop)``."""
    out, stop = _contingency_compiled(
        np.ascontiguousarray(starts, dtype=np.float64), np.ascontiguousarray(firsts, dtype=np.float64),
        np.ascontiguousarray(hold_steps, dtype=np.int64), int(k), int(substeps), float(tau_s),
        float(brake_step_mps), float(turn_step_radps),
    )
    return out, stop


def first_violation(
    states: np.ndarray, t_s: np.ndarray, stop: np.ndarray, time_grid: np.ndarray, origin: tuple[float, float, float],
    clear_grid: np.ndarray, edge: tuple[np.ndarray, np.ndarray], clear_origin: tuple[float, float, float],
    radius_m: np.ndarray,
    inv_speed: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The compiled form of ``planner.failsafe._first_violation_numpy``: ``states`` ``(M, K, 5)``,
    ``radius_m`` ``(M,)`` each path's disc radius in the wall check; ``edge`` is
    ``(MapClearance.edge_start, MapClearance.edge_cols)``: the occupied cells with a free side
    neighbour, row by row."""
    out, margin = _first_violation_compiled(
        np.ascontiguousarray(states, dtype=np.float64), np.ascontiguousarray(t_s, dtype=np.float64),
        np.ascontiguousarray(stop, dtype=np.int64), time_grid, origin[0], origin[1], origin[2],
        clear_grid, edge[0], edge[1], clear_origin[0], clear_origin[1],
        clear_origin[2], np.ascontiguousarray(np.broadcast_to(radius_m, stop.shape), dtype=np.float64).reshape(-1),
        float(inv_speed),
    )
    return out, margin


def speed_bound(
    robot: tuple[float, float, float, float], levels_v: np.ndarray, tick_s: float, hold_steps: np.ndarray, k: int,
    substeps: int, tau_s: float, brake_step_mps: float, turn_step_radps: float, t_s: np.ndarray,
    time_grid: np.ndarray, origin: tuple[float, float, float], inv_speed: float,
) -> float:
    """The compiled form of ``planner.failsafe.speed_bound_mps`` (its first steps, contingencies
    and the field's part of the test, walls not considered): the highest level that passes.

    Args:
        robot: ``(x, y, theta, omega)`` of the robot.
        levels_v: ``(L,)`` the speeds tried [m/s], ascending.
        tick_s: the tick's length [s].
        hold_steps, k, substeps, tau_s, brake_step_mps, turn_step_radps: the contingencies'
            schedule (``contingency``'s arguments).
        t_s: ``(k,)`` [s] time of each row.
        time_grid, origin: the field's times and ``(x0, y0, resolution)``.
        inv_speed: 1 / the hidden speed bound [s/m].
    """
    return float(_speed_bound_compiled(
        float(robot[0]), float(robot[1]), float(robot[2]), float(robot[3]),
        np.ascontiguousarray(levels_v, dtype=np.float64), float(tick_s), np.ascontiguousarray(hold_steps, dtype=np.int64),
        int(k), int(substeps), float(tau_s), float(brake_step_mps), float(turn_step_radps),
        np.ascontiguousarray(t_s, dtype=np.float64), time_grid, origin[0], origin[1], origin[2], float(inv_speed),
    ))


def assess(
    starts: np.ndarray, firsts: np.ndarray, schedule: tuple[np.ndarray, int, int, float, float, float, np.ndarray],
    field: tuple[np.ndarray, tuple[float, float, float]],
    walls: tuple[np.ndarray, tuple[np.ndarray, np.ndarray], tuple[float, float, float]],
    radius_m: np.ndarray, inv_speed: float, robot: tuple[float, float, float, float], levels: tuple[np.ndarray, float, int, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``contingency``, ``first_violation`` and ``speed_bound`` of one planning tick in one compiled call.

    Args:
        starts, firsts: ``(M, 5)`` the candidates' states at the start of the tick and one tick later.
        schedule: ``(hold_steps, k, substeps, tau_s, brake_step_mps, turn_step_radps, t_s)`` of
            the candidates' contingencies (``contingency``'s arguments, ``t_s`` its rows' times).
        field: the field's ``time_s`` and ``(x0, y0, resolution)``.
        walls: the map's ``clearance_m``, ``(edge_start, edge_cols)`` (``MapClearance``) and
            ``(x0, y0, resolution)``.
        radius_m: ``(M,)`` each start's disc radius in the wall check (``planner.failsafe.wall_radius_m``) [m].
        inv_speed: 1 / the hidden speed bound [s/m].
        robot: ``(x, y, theta, omega)`` of the robot, for the speed bound.
        levels: ``(levels_v, tick_s, k, t_s)`` of the speed bound's contingencies.

    Returns:
        ``(states (M, P, k, 5), stop (M, P), admissible (M,), first (M, P), margin (M,), v_bound)``.
    """
    hold_steps, k, substeps, tau, brake_step, turn_step, t_s = schedule
    time_grid, origin = field
    clear_grid, edge, corigin = walls
    levels_v, tick_s, k_levels, t_levels = levels
    out, stop, admissible, first, margin, v_bound = _assess_compiled(
        np.ascontiguousarray(starts, dtype=np.float64), np.ascontiguousarray(firsts, dtype=np.float64),
        hold_steps, int(k), int(substeps), float(tau), float(brake_step), float(turn_step), t_s,
        time_grid, origin[0], origin[1], origin[2], clear_grid, edge[0], edge[1], corigin[0], corigin[1],
        corigin[2],
        np.ascontiguousarray(np.broadcast_to(radius_m, (len(starts),)), dtype=np.float64), float(inv_speed),
        np.array(robot, dtype=np.float64), levels_v, float(tick_s), int(k_levels),
        t_levels,
    )
    return out, stop, admissible, first, margin, float(v_bound)


def wall_hits(
    from_W: np.ndarray, to_W: np.ndarray, need_m: np.ndarray, clear_grid: np.ndarray,
    edge: tuple[np.ndarray, np.ndarray],
    clear_origin: tuple[float, float, float],
) -> np.ndarray:
    """The compiled form of ``planner.failsafe.wall_hits_reference``: ``(N,)`` bool (``edge``:
    ``(MapClearance.edge_start, MapClearance.edge_cols)``)."""
    a = np.ascontiguousarray(from_W, dtype=np.float64).reshape(-1, 2)
    b = np.ascontiguousarray(to_W, dtype=np.float64).reshape(-1, 2)
    need = np.ascontiguousarray(need_m, dtype=np.float64).reshape(-1)
    out: np.ndarray = _wall_hits_compiled(a, b, need, clear_grid, edge[0], edge[1],
                                          clear_origin[0], clear_origin[1], clear_origin[2])
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) the loops now, not in the first tick."""
    if numba is None:
        return
    layer = np.ones((3, 3), dtype=bool)
    _geodesic_compiled(layer, np.eye(3, dtype=bool), 0.1, 0.14, 1.0)
    _geodesic_sweeps(layer, np.eye(3, dtype=bool), 0.1, 0.14, 1.0, 1)
    _coarse_layers_compiled(np.eye(5, dtype=bool), np.ones((2, 2), dtype=bool), np.zeros((2, 2), dtype=bool), 1, 2, 1.0)
    contingency(np.zeros((1, 5)), np.ones((1, 5)), np.array([0, 1]), 8, 2, 0.05, 0.1, 0.2)
    grid = np.zeros((3, 3))
    # The schedule's arrays are shared read-only ones in planner.failsafe: the same types here.
    t8, holds, levels = 0.05 * np.arange(8), np.array([0, 1]), np.array([0.0, 1.0])
    for shared in (t8, holds, levels):
        shared.flags.writeable = False
    speed_bound((0.0, 0.0, 0.0, 0.0), levels, 0.1, holds, 8, 2, 0.05, 0.1, 0.2, t8, grid, (0.0, 0.0, 1.0), 1.0)
    edge = (np.array([0, 1, 2, 3]), np.array([0, 1, 2]))
    assess(np.zeros((1, 5)), np.ones((1, 5)), (holds, 8, 2, 0.05, 0.1, 0.2, t8), (grid, (0.0, 0.0, 1.0)),
           (grid, edge, (0.0, 0.0, 1.0)), np.full(1, 0.3), 1.0, (0.0, 0.0, 0.0, 0.0), (levels, 0.1, 8, t8))
    occupied = np.zeros((4, 4), dtype=bool)
    travel_time_layers(occupied, occupied, (0, 2, 0, 2), 1, (0.0, 0.0, 0.1), np.zeros((1, 2)), np.ones(1), 2, 1.0,
                       (np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)), (0.1, 0.14), 1.0, 0.1, 0.5, 1.5)
    first_violation(np.zeros((1, 2, 5)), np.zeros(2), np.zeros(1, dtype=np.int64), grid, (0.0, 0.0, 1.0),
                    grid, edge, (0.0, 0.0, 1.0), np.zeros(1), 1.0)
