"""Compiled loops of ``planner.primitives``: the unicycle rollout of the primitive tree.

``rollout_states`` is ``planner.primitives.rollout``'s speed and turn-rate
ramps and midpoint-rule sums with no temporaries, the same float64 operations
in the same order (numba's cos and sin are libm's, which numpy's match to the
bit on this machine: 2 million random angles; ``tests/planner/test_fast_path.py``
would show otherwise).
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _ramps(v0, w0, v_targets, w_targets, per, t_steps, dv_up, dv_down, dw, dt):  # type: ignore[no-untyped-def]
        """Speed and turn rate ``(N, T+1)`` of ``rollout``: ramps to each primitive's targets."""
        n, segments = v_targets.shape
        v = np.empty((n, t_steps + 1))
        w = np.empty((n, t_steps + 1))
        for a in range(n):
            v[a, 0] = v0
            w[a, 0] = w0
            for k in range(segments):
                lo = k * per
                hi = t_steps if k == segments - 1 else min(lo + per, t_steps)
                if lo >= hi:
                    break
                sv, tv = v[a, lo], v_targets[a, k]
                sw, tw = w[a, lo], w_targets[a, k]
                for j in range(1, hi - lo + 1):
                    jf = float(j)
                    v[a, lo + j] = min(tv, sv + dv_up * jf) if tv >= sv else max(tv, sv - dv_down * jf)
                    w[a, lo + j] = min(tw, sw + dw * jf) if tw >= sw else max(tw, sw - dw * jf)
        return v, w

    @numba.njit(cache=True, nogil=True)
    def _integrate(x0, y0, th0, v, w, dt, out):  # type: ignore[no-untyped-def]
        """Heading, position (midpoint rule, cumulative sums in order) and the rows of ``out``."""
        n, t_steps = v.shape[0], v.shape[1] - 1
        for a in range(n):
            out[a, 0, 0] = x0
            out[a, 0, 1] = y0
            turned = 0.0
            sx = 0.0
            sy = 0.0
            th_prev = th0
            out[a, 0, 2] = th0
            for t in range(t_steps):
                turned += 0.5 * (w[a, t] + w[a, t + 1]) * dt
                th = th0 + turned
                th_mid = 0.5 * (th_prev + th)
                step = 0.5 * (v[a, t] + v[a, t + 1]) * dt
                sx += step * np.cos(th_mid)
                sy += step * np.sin(th_mid)
                out[a, t + 1, 0] = x0 + sx
                out[a, t + 1, 1] = y0 + sy
                out[a, t + 1, 2] = th
                th_prev = th
            for t in range(t_steps + 1):
                out[a, t, 3] = v[a, t]
                out[a, t, 4] = w[a, t]
        return out


def rollout_states(
    v_targets: np.ndarray, omega_targets: np.ndarray, steps_per_primitive: int, dt_s: float,
    start: tuple[float, float, float, float, float], limits: tuple[float, float, float], horizon_steps: int,
) -> np.ndarray:
    """``planner.primitives.rollout`` by compiled loops: ``(N, T+1, 5)``.

    Args:
        start: ``(x, y, theta, v, omega)`` of the robot.
        limits: ``(a_max dt, a_brake dt, omega_acc_max dt)`` per-step changes.
    """
    x0, y0, th0, v0, w0 = start
    dv_up, dv_down, dw = limits
    v, w = _ramps(float(v0), float(w0), v_targets, omega_targets, int(steps_per_primitive), int(horizon_steps),
                     dv_up, dv_down, dw, dt_s)
    out = np.empty((v.shape[0], horizon_steps + 1, 5))
    _integrate(float(x0), float(y0), float(th0), v, w, dt_s, out)
    return out

