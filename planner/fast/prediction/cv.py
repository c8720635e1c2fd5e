"""Compiled loop of ``planner.prediction.cv``: the constant-velocity predictor's samples (CVM-S).

``planner.prediction.cv.ConstantVelocityPredictor.predict`` turns each
sample's heading noise and speed factor into a path with a dozen numpy
operations on ``(H, S, T)`` arrays (``planner.prediction.cv.cv_samples_numpy``).
``cv_samples`` does the same float64 operations, in the same order, one sample
at a time: the turned velocity ``(cos a vx - sin a vy, sin a vx + cos a vy)``,
times the speed factor, times ``dt``, summed step after step as ``np.cumsum``
does, added to the last position; the heading walk is summed the same way from
its drawn steps. numba's cos and sin are libm's, which numpy's match to the
bit on this machine (``planner.fast.primitives`` says how that was checked);
the test ``tests/planner/test_cv.py`` compares both paths value for value.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _cv_samples_compiled(last, velocity, offset, walk_steps, angle_scale, factor, dt):  # type: ignore[no-untyped-def]
        h, s, t = walk_steps.shape
        out = np.empty((h, s, t, 2))
        for i in range(h):
            vx, vy, scale = velocity[i, 0], velocity[i, 1], angle_scale[i]
            for j in range(s):
                f = factor[i, j]
                sum_x = 0.0
                sum_y = 0.0
                walk = 0.0
                for k in range(t):
                    walk = walk_steps[i, j, 0] if k == 0 else walk + walk_steps[i, j, k]
                    a = (offset[i, j] + walk) * scale
                    c, sn = np.cos(a), np.sin(a)
                    step_x = (c * vx - sn * vy) * f * dt
                    step_y = (sn * vx + c * vy) * f * dt
                    if k == 0:
                        sum_x, sum_y = step_x, step_y
                    else:
                        sum_x += step_x
                        sum_y += step_y
                    out[i, j, k, 0] = last[i, 0] + sum_x
                    out[i, j, k, 1] = last[i, 1] + sum_y
        return out


def cv_samples(
    last: np.ndarray,
    velocity: np.ndarray,
    offset: np.ndarray,
    walk_steps: np.ndarray,
    angle_scale: np.ndarray,
    factor: np.ndarray,
    dt: float,
) -> np.ndarray:
    """``planner.prediction.cv.cv_samples_numpy`` in one compiled loop (same arguments)."""
    return np.asarray(
        _cv_samples_compiled(
            np.ascontiguousarray(last, dtype=np.float64),
            np.ascontiguousarray(velocity, dtype=np.float64),
            np.ascontiguousarray(offset, dtype=np.float64),
            np.ascontiguousarray(walk_steps, dtype=np.float64),
            np.ascontiguousarray(angle_scale, dtype=np.float64),
            np.ascontiguousarray(factor, dtype=np.float64),
            float(dt),
        )
    )
