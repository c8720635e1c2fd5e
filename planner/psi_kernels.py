"""The compiled walk of the hidden Psi (the ``distilled`` guard's draw of ``sample_unseen_humans``).

Sharma & How, "Look Before You Leap" (§IV): the hypothetical humans of the
visibility-aware rho start in unseen free cells and walk into the seen region
at constant velocity, stopped short of the first wall
(``planner.risk.sample_unseen_humans``). Once the random draws are made (in
numpy, in the reference's order, so the same numbers), the rest is a dozen
numpy operations on 256 walkers; ``psi_walks`` does the same float64
arithmetic per walker in one compiled loop, the wall stop included
(``planner.fast_kernels``'s sphere tracing). numba's atan2, cos and sin are
libm's, as numpy's are on this machine; the test compares both paths value
for value on the bench scene.
"""

from __future__ import annotations

import numpy as np

from planner.fast_kernels import _free_run
from planner.pair_kernels import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _psi_walks(  # type: ignore[no-untyped-def]
        start_row, start_col, near_row, near_col, jitter, toward, turn, speed_fraction,
        eye_x, eye_y, ox, oy, res, top_speed, dt, horizon_steps, clearance, max_strides,
    ):
        p = start_row.size
        start = np.empty((p, 2))
        unit = np.empty((p, 2))
        speed = np.empty(p)
        t_end = dt * horizon_steps
        limit = -np.inf
        for i in range(p):
            sx = (ox + (start_col[i] + 0.5) * res) + jitter[i, 0] * res
            sy = (oy + (start_row[i] + 0.5) * res) + jitter[i, 1] * res
            start[i, 0], start[i, 1] = sx, sy
            if toward[i]:
                ax, ay = eye_x - sx, eye_y - sy
            else:
                ax = (ox + (near_col[i] + 0.5) * res) - sx
                ay = (oy + (near_row[i] + 0.5) * res) - sy
            heading = np.arctan2(ay, ax) + turn[i]
            v = top_speed * speed_fraction[i]
            speed[i] = v
            norm = max(v, 1e-9)
            unit[i, 0] = (np.cos(heading) * v) / norm
            unit[i, 1] = (np.sin(heading) * v) / norm
            limit = max(limit, v * t_end)
        rows, cols = clearance.shape
        free_m = _free_run(start, unit, clearance, ox, oy, res, rows, cols, limit, max_strides)
        path = np.empty((p, horizon_steps, 2))
        for i in range(p):
            for t in range(horizon_steps):
                travel = min(speed[i] * (dt * (t + 1)), free_m[i])
                path[i, t, 0] = start[i, 0] + unit[i, 0] * travel
                path[i, t, 1] = start[i, 1] + unit[i, 1] * travel
        return start, path


def psi_walks(
    start_row: np.ndarray,
    start_col: np.ndarray,
    near_row: np.ndarray,
    near_col: np.ndarray,
    jitter: np.ndarray,
    toward: np.ndarray,
    turn_rad: np.ndarray,
    speed_fraction: np.ndarray,
    eye_W: np.ndarray,
    origin_x_m: float,
    origin_y_m: float,
    resolution_m: float,
    top_speed_mps: float,
    dt_s: float,
    horizon_steps: int,
    clearance_m: np.ndarray,
    max_strides: int = 24,
) -> tuple[np.ndarray, np.ndarray]:
    """``(start (P, 2), path (P, T, 2))`` [m] of walkers from their drawn cells and noise.

    Args:
        start_row, start_col: ``(P,)`` the drawn start cells.
        near_row, near_col: ``(P,)`` each start cell's nearest seen free cell.
        jitter: ``(P, 2)`` the drawn offsets within the cell [cells].
        toward: ``(P,)`` bool, the walker aims at the eye (else at its nearest seen cell).
        turn_rad: ``(P,)`` the drawn heading turn [rad].
        speed_fraction: ``(P,)`` the drawn share of the top speed.
        eye_W: ``(2,)`` [m] the robot's eye.
        origin_x_m, origin_y_m, resolution_m: the window's grid.
        top_speed_mps: hypothetical humans' top speed [m/s].
        dt_s: step [s].
        horizon_steps: T.
        clearance_m: ``(rows, cols)`` [m] the window's clearance (the wall stop).
        max_strides: the sphere tracing's stride limit (``planner.risk.free_run_m``).
    """
    assert numba is not None, "psi_walks is the compiled path; planner.risk keeps the numpy one"
    return _psi_walks(  # type: ignore[no-any-return]
        np.ascontiguousarray(start_row, dtype=np.int64), np.ascontiguousarray(start_col, dtype=np.int64),
        np.ascontiguousarray(near_row, dtype=np.int64), np.ascontiguousarray(near_col, dtype=np.int64),
        np.ascontiguousarray(jitter, dtype=np.float64), np.ascontiguousarray(toward, dtype=np.bool_),
        np.ascontiguousarray(turn_rad, dtype=np.float64), np.ascontiguousarray(speed_fraction, dtype=np.float64),
        float(eye_W[0]), float(eye_W[1]), float(origin_x_m), float(origin_y_m), float(resolution_m),
        float(top_speed_mps), float(dt_s), int(horizon_steps),
        np.ascontiguousarray(clearance_m, dtype=np.float64), int(max_strides),
    )
