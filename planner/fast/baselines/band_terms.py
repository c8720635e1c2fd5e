"""Compiled residuals of HATEB's timed elastic band (``planner.baselines.band_terms``).

The residual vector of ``BandProblem._blocks`` for a batch of variable vectors,
element by element with the reference's float64 arithmetic in its order (no
fused multiply-adds; a two-element ``np.sum`` or ``np.linalg.norm`` is one
addition), so the result is the reference's to the bit: the band's solves,
which are chaotic in their input (docs/BASELINES.md), take the same steps on
either path. ``np.maximum(a, b)`` is ``a`` where ``a > b`` or ``a`` is NaN, else
``b`` (so ``np.maximum(0.0, -0.0)`` is ``-0.0``), and ``hinge`` keeps that.
numba's cos, sin, atan2 and sqrt are libm's, as numpy's are on the pinned kernels
of the golden set (no AVX-512). The wall clearance is scipy's interpolation,
computed before the call.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _npmax(a, b):  # type: ignore[no-untyped-def]
        return a if (a > b or a != a) else b

    @numba.njit(cache=True, nogil=True)
    def _band_residuals(z, robot, goal, human_at, human_vel, contact, clearance, w, out):  # type: ignore[no-untyped-def]
        """``out (B, M)`` the stacked weighted residuals of ``z (B, 4N)`` (the reference's ``TERMS`` order).

        ``robot`` is ``(x, y, theta, v)``; ``w`` holds the weights and limits in the order of
        ``WEIGHT_ORDER``; ``clearance (B, N)`` is the wall distance less the
        robot's radius at poses 1..N.
        """
        bsz = z.shape[0]
        n = z.shape[1] // 4
        h = human_at.shape[0]
        (w_kin, w_fwd, w_speed, w_turn, w_accel, w_time, w_walls, wall_margin, w_safety, safety_margin,
         w_ttc, ttc_thr, w_dir, w_goal, v_max, omega_max, a_max) = (
            w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12], w[13], w[14],
            w[15], w[16])
        px = np.empty(n + 1)
        py = np.empty(n + 1)
        pt = np.empty(n + 1)
        c = np.empty(n + 1)
        s = np.empty(n + 1)
        v = np.empty(n)
        vrx = np.empty(n)
        vry = np.empty(n)
        for bi in range(bsz):
            row = out[bi]
            px[0], py[0], pt[0] = robot[0], robot[1], robot[2]
            for k in range(n):
                px[k + 1] = z[bi, k]
                py[k + 1] = z[bi, n + k]
                pt[k + 1] = z[bi, 2 * n + k]
            for k in range(n + 1):
                c[k] = np.cos(pt[k])
                s[k] = np.sin(pt[k])
            for k in range(n):
                dts = z[bi, 3 * n + k]
                dx = px[k + 1] - px[k]
                dy = py[k + 1] - py[k]
                along = dx * c[k] + dy * s[k]
                vk = along / dts
                dth = pt[k + 1] - pt[k]
                omega = np.arctan2(np.sin(dth), np.cos(dth)) / dts
                v[k] = vk
                row[k] = w_kin * ((c[k] + c[k + 1]) * dy - (s[k] + s[k + 1]) * dx)
                row[n + k] = w_fwd * _npmax(0.0, -along)
                row[2 * n + k] = w_speed * _npmax(0.0, abs(vk) - v_max)
                row[3 * n + k] = w_turn * _npmax(0.0, abs(omega) - omega_max)
                if k == 0:
                    v_prev = robot[3]
                    span = dts
                else:
                    v_prev = v[k - 1]
                    span = 0.5 * (z[bi, 3 * n + k - 1] + dts)
                row[4 * n + k] = w_accel * _npmax(0.0, abs(vk - v_prev) / span - a_max)
                row[5 * n + k] = w_time * dts
                row[6 * n + k] = w_walls * _npmax(0.0, wall_margin - clearance[bi, k])
                vrx[k] = vk * c[k]
                vry[k] = vk * s[k]
            base = 7 * n
            for hi in range(h):
                safe = contact[hi] + safety_margin
                reach = contact[hi] + 0.1
                reach2 = reach * reach
                hvx, hvy = human_vel[hi, 0], human_vel[hi, 1]
                for k in range(n):
                    j = hi * n + k
                    kv = k + 1 if k + 1 < n else n - 1  # the velocity leaving pose k + 1
                    vpx, vpy = vrx[kv], vry[kv]
                    rx = human_at[hi, k, 0] - px[k + 1]
                    ry = human_at[hi, k, 1] - py[k + 1]
                    dist = np.sqrt(rx * rx + ry * ry)
                    row[base + j] = w_safety * _npmax(0.0, safe - dist)
                    wx = hvx - vpx
                    wy = hvy - vpy
                    a = wx * wx + wy * wy
                    b = 2.0 * (rx * wx + ry * wy)
                    cc = dist * dist - reach2
                    disc = b * b - 4.0 * a * cc
                    if cc <= 0.0:
                        ttc = 0.0
                    elif b < 0.0 and disc > 0.0 and a > 1e-9:
                        ttc = (-b - np.sqrt(_npmax(disc, 0.0))) / _npmax(2.0 * a, 1e-9)
                    else:
                        ttc = np.inf
                    row[base + h * n + j] = w_ttc * _npmax(0.0, 1.0 - ttc / ttc_thr)
                    norm = _npmax(dist, 1e-6)
                    ux = rx / norm
                    uy = ry / norm
                    toward_h = _npmax(0.0, vpx * ux + vpy * uy)
                    toward_r = _npmax(0.0, -(hvx * ux + hvy * uy))
                    row[base + 2 * h * n + j] = w_dir * np.sqrt(toward_h * toward_r) / _npmax(dist, 1.0)
            end = base + 3 * h * n
            row[end] = w_goal * (px[n] - goal[0])
            row[end + 1] = w_goal * (py[n] - goal[1])


#: The weights and limits ``band_residuals`` takes, in order (``BandWeights`` fields, then the limits).
WEIGHT_ORDER = ("kinematics", "forward", "speed", "turn", "accel", "time", "walls", "wall_margin_m", "safety",
                "safety_margin_m", "ttc", "ttc_threshold_s", "direction", "goal", "v_max_mps", "omega_max_radps",
                "accel_mps2")


def band_residuals(z: np.ndarray, robot: np.ndarray, goal: np.ndarray, human_at: np.ndarray,
                   human_vel: np.ndarray, contact: np.ndarray, clearance: np.ndarray,
                   weights: np.ndarray) -> np.ndarray:
    """The stacked residuals ``(B, 7N + 3HN + 2)`` of ``z (B, 4N)``, compiled (see the module docstring)."""
    n = z.shape[1] // 4
    out = np.empty((z.shape[0], 7 * n + 3 * human_at.shape[0] * n + 2))
    _band_residuals(np.ascontiguousarray(z, dtype=np.float64), robot, goal, human_at, human_vel, contact,
                    np.ascontiguousarray(clearance, dtype=np.float64), weights, out)
    return out
