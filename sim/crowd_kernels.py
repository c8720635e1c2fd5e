"""Compiled loops of one crowd step, float for float the numpy reference in ``sim.forces`` and ``sim.crowd``.

The social-force crowd (Helbing & Molnár, "Social force model for pedestrian
dynamics", Phys. Rev. E 51, 1995) spends a 50-human step in some eighty small
numpy calls; these numba loops fuse them. Each kernel repeats the reference's
floating-point operations in the reference's order, so a crowd stepped with
them is bit-identical to one stepped with numpy (``tests/sim/test_crowd_kernels.py``
checks positions after hundreds of steps with ``==``):

- ``pair_geometry``: ``sim.forces.pair_geometry`` (offsets, distances, inverse);
- ``fov_weights``: ``sim.forces.fov_weights``;
- ``agent_sums``: ``sim.forces.agent_pair_accels`` and ``agents_accel``, the
  row sums in numpy's own pairwise order (``_pairwise_sum``: eight
  accumulators per block of at most 128, halves above). The exponential is
  left to numpy (``np.exp``): numba's ``exp`` (the C library's) differs from
  numpy's vectorised one in the last bit for about one value in twenty;
- ``euler_and_near_pairs`` and ``project_straight``: ``Crowd._integrate``'s
  Euler step, speed cap and candidate pairs, and ``sim.projection.project`` for the
  straight hallway without boxes (``bincount`` sums in index order).

``PEEKPASS_KERNELS=numpy`` in the environment, read once at import (the same
switch as ``planner.pair_kernels``), or ``Crowd(kernels="numpy")`` selects the
reference; without numba the reference is used.
"""

from __future__ import annotations

import os

import numpy as np

try:  # pragma: no cover - numba is a declared dependency; the fallback keeps the simulator importable
    import numba
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]

#: ``"numba"`` or ``"numpy"``: the crowd's default kernels.
BACKEND = "numpy" if numba is None or os.environ.get("PEEKPASS_KERNELS", "").lower() == "numpy" else "numba"
#: The names ``Crowd(kernels=...)`` accepts.
KERNELS = ("numba", "numpy")


def resolve(kernels: str | None) -> str:
    """The kernels a crowd uses: ``kernels`` if given (checked), else ``BACKEND``; numpy without numba.

    Raises:
        ValueError: an unknown name.
    """
    name = BACKEND if kernels is None else kernels
    if name not in KERNELS:
        raise ValueError(f"unknown crowd kernels {name!r}; valid: {', '.join(KERNELS)}")
    return "numpy" if numba is None else name


if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _block_sum(a, lo, n):  # type: ignore[no-untyped-def]
        """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128``: one loop, or eight accumulators."""
        if n < 8:
            res = 0.0
            for k in range(lo, lo + n):
                res += a[k]
            return res
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        whole = n - n % 8
        while i < whole:
            k = lo + i
            r0 += a[k]
            r1 += a[k + 1]
            r2 += a[k + 2]
            r3 += a[k + 3]
            r4 += a[k + 4]
            r5 += a[k + 5]
            r6 += a[k + 6]
            r7 += a[k + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res

    @numba.njit(cache=True, nogil=True)
    def _pairwise_sum(a, lo, n):  # type: ignore[no-untyped-def]
        """numpy's pairwise sum of ``a[lo:lo + n]`` (``np.add.reduce`` along a contiguous axis).

        Above 128 values numpy sums the two halves (the first a multiple of 8
        long) and adds them; this walks the same tree with an explicit stack
        (numba's cache does not reload recursive functions safely).
        """
        if n <= 128:
            return _block_sum(a, lo, n)
        los = np.empty(64, dtype=np.int64)
        ns = np.empty(64, dtype=np.int64)
        right_done = np.zeros(64, dtype=np.bool_)
        lefts = np.empty(64)
        top = 0
        los[0], ns[0], right_done[0] = lo, n, False
        while True:
            # Descend left while the frame is above one block.
            while ns[top] > 128:
                half = ns[top] // 2
                half -= half % 8
                los[top + 1], ns[top + 1], right_done[top + 1] = los[top], half, False
                top += 1
            val = _block_sum(a, los[top], ns[top])
            # Return ``val`` up the stack.
            while True:
                if top == 0:
                    return val
                top -= 1
                if not right_done[top]:
                    lefts[top] = val
                    right_done[top] = True
                    half = ns[top] // 2
                    half -= half % 8
                    los[top + 1], ns[top + 1], right_done[top + 1] = los[top] + half, ns[top] - half, False
                    top += 1
                    break
                val = lefts[top] + val

    @numba.njit(cache=True, nogil=True)
    def _pair_geometry(pos, vel, with_robot, robot_xy, robot_v):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        m = n + 1 if with_robot else n
        ox = np.empty(m)
        oy = np.empty(m)
        ovx = np.empty(m)
        for j in range(n):
            ox[j] = pos[j, 0]
            oy[j] = pos[j, 1]
            ovx[j] = vel[j, 0]
        if with_robot:
            ox[n] = robot_xy[0]
            oy[n] = robot_xy[1]
            ovx[n] = robot_v[0]
        dx = np.empty((n, m))
        dy = np.empty((n, m))
        dist = np.empty((n, m))
        inv = np.empty((n, m))
        for i in range(n):
            xi, yi = pos[i, 0], pos[i, 1]
            for j in range(m):
                a = xi - ox[j]
                b = yi - oy[j]
                dx[i, j] = a
                dy[i, j] = b
                d = np.inf if j == i else np.sqrt(a * a + b * b)
                if d < 1e-6:
                    d = 1e-6
                dist[i, j] = d
                inv[i, j] = 1.0 / d
        return dx, dy, dist, inv, oy, ovx

    @numba.njit(cache=True, nogil=True)
    def _fov_weights(dx, dy, inv, hx, hy, base, c1):  # type: ignore[no-untyped-def]
        n, m = dx.shape
        w = np.empty((n, m))
        for i in range(n):
            for j in range(m):
                w[i, j] = base - c1 * (dx[i, j] * hx[i] + dy[i, j] * hy[i]) * inv[i, j]
        return w

    @numba.njit(cache=True, nogil=True)
    def _agent_sums(gain, decay, w, inv, dx, dy):  # type: ignore[no-untyped-def]
        n, m = dx.shape
        pair_x = np.empty((n, m))
        pair_y = np.empty((n, m))
        accel = np.empty((n, 2))
        for i in range(n):
            for j in range(m):
                s = gain[i, j] * decay[i, j] * w[i, j] * inv[i, j]
                pair_x[i, j] = s * dx[i, j]
                pair_y[i, j] = s * dy[i, j]
            accel[i, 0] = _pairwise_sum(pair_x[i], 0, m)
            accel[i, 1] = _pairwise_sum(pair_y[i], 0, m)
        return accel, pair_x, pair_y

    @numba.njit(cache=True, nogil=True)
    def _euler_and_near_pairs(pos, vel, accel, v0, act, dt, factor, min_cap, dist, reach, margin):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        moved = 0.0
        for k in range(n):
            vx = vel[k, 0] + accel[k, 0] * dt
            vy = vel[k, 1] + accel[k, 1] * dt
            cap = max(v0[k] * factor, min_cap)
            speed = np.sqrt(vx * vx + vy * vy)
            if speed > cap:
                ratio = cap / speed
                vx *= ratio
                vy *= ratio
            if not act[k]:
                vx = 0.0
                vy = 0.0
            vel[k, 0] = vx
            vel[k, 1] = vy
            pos[k, 0] += vx * dt
            pos[k, 1] += vy * dt
            s = np.sqrt(vx * vx + vy * vy)
            if s > moved:
                moved = s
        threshold = 2.0 * (moved * dt) + margin
        count = 0
        for a in range(n):
            if act[a]:
                for b in range(a + 1, n):
                    if act[b] and dist[a, b] - reach[a, b] < threshold:
                        count += 1
        ii = np.empty(count, dtype=np.int64)
        jj = np.empty(count, dtype=np.int64)
        count = 0
        for a in range(n):
            if act[a]:
                for b in range(a + 1, n):
                    if act[b] and dist[a, b] - reach[a, b] < threshold:
                        ii[count] = a
                        jj[count] = b
                        count += 1
        return ii, jj

    @numba.njit(cache=True, nogil=True)
    def _project_straight(pos, r, act, ii, jj, with_robot, rxy, rr, half_width, tol, iterations):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        k_pairs = ii.size
        dxs = np.empty(k_pairs)
        dys = np.empty(k_pairs)
        dists = np.empty(k_pairs)
        overlaps = np.empty(k_pairs)
        rxs = np.empty(n)
        rys = np.empty(n)
        rds = np.empty(n)
        ovs = np.zeros(n)
        sum_ix = np.empty(n)
        sum_iy = np.empty(n)
        sum_jx = np.empty(n)
        sum_jy = np.empty(n)
        for _ in range(iterations):
            worst_pair = -np.inf
            for k in range(k_pairs):
                a, b = ii[k], jj[k]
                dx = pos[a, 0] - pos[b, 0]
                dy = pos[a, 1] - pos[b, 1]
                d = max(np.sqrt(dx * dx + dy * dy), 1e-9)
                ov = (r[a] + r[b]) - d
                dxs[k], dys[k], dists[k], overlaps[k] = dx, dy, d, ov
                if ov > worst_pair:
                    worst_pair = ov
            worst_robot = -np.inf
            for k in range(n):
                if with_robot:
                    x = pos[k, 0] - rxy[0]
                    y = pos[k, 1] - rxy[1]
                    d = max(np.sqrt(x * x + y * y), 1e-9)
                    rxs[k], rys[k], rds[k] = x, y, d
                    ovs[k] = r[k] + rr - d if act[k] else 0.0
                else:
                    ovs[k] = 0.0
                if ovs[k] > worst_robot:
                    worst_robot = ovs[k]
            worst = max(worst_pair if k_pairs else 0.0, worst_robot if n else 0.0)
            if worst <= tol:
                break
            for k in range(n):
                sum_ix[k] = 0.0
                sum_iy[k] = 0.0
                sum_jx[k] = 0.0
                sum_jy[k] = 0.0
            for k in range(k_pairs):
                push = 0.5 * overlaps[k] / dists[k] if overlaps[k] > 0 else 0.0
                px = push * dxs[k]
                py = push * dys[k]
                sum_ix[ii[k]] += px
                sum_iy[ii[k]] += py
                sum_jx[jj[k]] += px
                sum_jy[jj[k]] += py
            for k in range(n):
                pos[k, 0] += sum_ix[k] - sum_jx[k]
                pos[k, 1] += sum_iy[k] - sum_jy[k]
                if ovs[k] > 0:
                    pos[k, 0] += ovs[k] * rxs[k] / rds[k]
                    pos[k, 1] += ovs[k] * rys[k] / rds[k]
                pos[k, 1] = min(max(pos[k, 1], -half_width + r[k]), half_width - r[k])
        for k in range(n):
            pos[k, 1] = min(max(pos[k, 1], -half_width + r[k]), half_width - r[k])

    @numba.njit(cache=True, nogil=True)
    def _headings(vel, e, min_speed):  # type: ignore[no-untyped-def]
        n = vel.shape[0]
        out = np.empty((n, 2))
        for k in range(n):
            speed = np.sqrt(vel[k, 0] * vel[k, 0] + vel[k, 1] * vel[k, 1])
            if speed > min_speed:
                out[k, 0] = vel[k, 0] / speed
                out[k, 1] = vel[k, 1] / speed
            else:
                out[k, 0] = e[k, 0]
                out[k, 1] = e[k, 1]
        return out

    @numba.njit(cache=True, nogil=True)
    def _driving_anchors(v0, e, vel, tau, pos, anchors, gain, standing_speed):  # type: ignore[no-untyped-def]
        n = vel.shape[0]
        driving = np.empty((n, 2))
        anchor = np.zeros((n, 2))
        for k in range(n):
            for c in range(2):
                driving[k, c] = (v0[k] * e[k, c] - vel[k, c]) / tau
                if v0[k] < standing_speed:
                    anchor[k, c] = -(gain * (pos[k, c] - anchors[k, c]))
        return driving, anchor

    @numba.njit(cache=True, nogil=True)
    def _total(driving, anchors, agents, walls, obstacles, act):  # type: ignore[no-untyped-def]
        n = driving.shape[0]
        total = np.empty((n, 2))
        for k in range(n):
            for c in range(2):
                total[k, c] = (((driving[k, c] + anchors[k, c]) + agents[k, c]) + walls[k, c]) + obstacles[k, c]
                if not act[k]:
                    total[k, c] = 0.0
        return total

    @numba.njit(cache=True, nogil=True)
    def _exits(pos, directions, act, routed, length):  # type: ignore[no-untyped-def]
        n = pos.shape[0]
        gone = np.zeros(n, dtype=np.bool_)
        for k in range(n):
            if act[k] and not routed[k]:
                gone[k] = (directions[k] > 0 and pos[k, 0] > length) or (directions[k] < 0 and pos[k, 0] < 0.0)
        return gone


def pair_geometry(
    positions_W: np.ndarray, velocities_W: np.ndarray, robot_xy_W: np.ndarray | None, robot_velocity_W: np.ndarray | None
) -> tuple[np.ndarray, ...]:
    """``sim.forces.pair_geometry``'s arrays: ``dx, dy, dist, inv`` ``(N, M)`` and ``others_y, others_vx`` ``(M,)``."""
    with_robot = robot_xy_W is not None
    rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
    rv = np.zeros(2) if robot_velocity_W is None else np.asarray(robot_velocity_W, dtype=float)
    out: tuple[np.ndarray, ...] = _pair_geometry(positions_W, velocities_W, with_robot, rxy, rv)
    return out


def fov_weights(
    dx_m: np.ndarray, dy_m: np.ndarray, inv_dist_per_m: np.ndarray, headings_W: np.ndarray, fov_lambda: float
) -> np.ndarray:
    """``sim.forces.fov_weights`` from the pair arrays."""
    c1 = 0.5 * (1.0 - fov_lambda)
    hx = np.ascontiguousarray(headings_W[:, 0])
    hy = np.ascontiguousarray(headings_W[:, 1])
    weight: np.ndarray = _fov_weights(dx_m, dy_m, inv_dist_per_m, hx, hy, fov_lambda + c1, c1)
    return weight


def agent_sums(
    gain_mps2: np.ndarray, dist_m: np.ndarray, weights: np.ndarray, inv_dist_per_m: np.ndarray,
    dx_m: np.ndarray, dy_m: np.ndarray, range_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sim.forces.agents_accel`` ``(N, 2)`` and the pair repulsions ``(N, M)`` x and y of ``agent_pair_accels``."""
    decay = dist_m * (-1.0 / range_m)
    np.exp(decay, out=decay)  # numpy's exp, as the reference (see the module docstring)
    out: tuple[np.ndarray, np.ndarray, np.ndarray] = _agent_sums(gain_mps2, decay, weights, inv_dist_per_m, dx_m, dy_m)
    return out


def headings(velocities_W: np.ndarray, desired_directions: np.ndarray, min_speed_mps: float) -> np.ndarray:
    """``sim.forces.headings``."""
    out: np.ndarray = _headings(velocities_W, np.ascontiguousarray(desired_directions), min_speed_mps)
    return out


def driving_and_anchors(
    desired_speeds_mps: np.ndarray, desired_directions: np.ndarray, velocities_W: np.ndarray, tau_s: float,
    positions_W: np.ndarray, anchors_W: np.ndarray, anchor_gain_per_s2: float, standing_speed_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``sim.forces.driving_accel`` and ``anchor_accel``, each ``(N, 2)`` [m/s^2]."""
    out: tuple[np.ndarray, np.ndarray] = _driving_anchors(
        desired_speeds_mps, np.ascontiguousarray(desired_directions), velocities_W, tau_s, positions_W, anchors_W,
        anchor_gain_per_s2, standing_speed_mps,
    )
    return out


def total(
    driving_W: np.ndarray, anchors_W: np.ndarray, agents_W: np.ndarray, walls_W: np.ndarray,
    obstacles_W: np.ndarray, active: np.ndarray,
) -> np.ndarray:
    """``sim.forces.ForceTerms.total_W`` with parked slots zeroed, ``(N, 2)`` [m/s^2]."""
    out: np.ndarray = _total(driving_W, anchors_W, agents_W, walls_W, obstacles_W, active)
    return out


def exits(positions_W: np.ndarray, directions: np.ndarray, active: np.ndarray, routed: np.ndarray, length_m: float) -> np.ndarray:
    """Walking, unrouted humans past their exit end ``(N,)`` (``Crowd._cycle_ends``)."""
    out: np.ndarray = _exits(positions_W, directions, active, routed, length_m)
    return out


def euler_and_near_pairs(
    positions_W: np.ndarray, velocities_W: np.ndarray, accel_W: np.ndarray, desired_speeds_mps: np.ndarray,
    active: np.ndarray, dt_s: float, max_speed_factor: float, min_speed_cap_mps: float,
    dist_m: np.ndarray, reach_m: np.ndarray, margin_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Euler step and speed cap in place; the pairs ``(i, j)``, ``i < j``, close enough to be projected."""
    out: tuple[np.ndarray, np.ndarray] = _euler_and_near_pairs(
        positions_W, velocities_W, accel_W, desired_speeds_mps, active, dt_s, max_speed_factor,
        min_speed_cap_mps, dist_m, reach_m, margin_m,
    )
    return out


def project_straight(
    positions_W: np.ndarray, radii_m: np.ndarray, active: np.ndarray, i: np.ndarray, j: np.ndarray,
    robot_xy_W: np.ndarray | None, robot_radius_m: float, half_width_m: float, tolerance_m: float, iterations: int,
) -> None:
    """``sim.projection.project`` in the straight hallway without boxes, in place."""
    rxy = np.zeros(2) if robot_xy_W is None else np.asarray(robot_xy_W, dtype=float)
    _project_straight(
        positions_W, radii_m, active, i, j, robot_xy_W is not None, rxy, robot_radius_m, half_width_m,
        tolerance_m, iterations,
    )


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, not inside the first timed step."""
    global _warm
    if _warm or numba is None:
        return
    _warm = True
    pos = np.array([[0.0, 0.0], [1.0, 0.1]])
    vel = np.zeros((2, 2))
    dx, dy, dist, inv, _, _ = pair_geometry(pos, vel, np.array([2.0, 0.0]), None)
    e = np.tile([1.0, 0.0], (2, 1))
    w = fov_weights(dx, dy, inv, headings(vel, e, 0.1), 0.35)
    driving, anchors = driving_and_anchors(np.ones(2), e, vel, 0.5, pos, pos, 2.0, 0.05)
    act = np.ones(2, dtype=bool)
    total(driving, anchors, driving, driving, driving, act)
    exits(pos, np.ones(2), act, ~act, 10.0)
    reach = np.full(dx.shape, 0.5)
    agent_sums(reach, dist, w, inv, dx, dy, 0.3)
    i, j = euler_and_near_pairs(pos, vel, np.zeros((2, 2)), np.ones(2), act, 0.05, 1.3, 0.5, dist, reach, 0.4)
    project_straight(pos, np.full(2, 0.25), act, i, j, np.array([2.0, 0.0]), 0.3, 1.5, 0.002, 20)
