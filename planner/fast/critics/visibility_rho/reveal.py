"""Compiled loops of ``planner.critics.visibility_rho.reveal``: the per-step loss of listed pairs and the reveal checks.

- ``pair_steps`` and ``capped_max``: ``planner.critics.visibility_rho.reveal.pair_steps_numpy``
  and ``capped_max_numpy`` (the kernel is ``planner.fast.closest_approach.kernel_at``,
  float32 arithmetic in the same order; ``tests/planner/test_pair_kernels.py``);
- ``reveal_steps``: the reveal loop of ``planner.critics.visibility_rho.reveal.reveal_aware_risk``.
  A hypothetical human costs a candidate only until the candidate's own sensor
  footprint would have seen it early enough to stop (Sharma & How, "Look Before
  You Leap", §IV, as extended there). The reference finds, for every close
  (candidate, hypothetical human) pair, the first check step at which the
  candidate sees it, one numpy pass over all still-hidden pairs per check step;
  this loop does the same passes pair by pair with the reference's arithmetic
  (float64 footprint and wall tests, the float32 occluding-disc test), without
  the per-step temporaries; cos and sin of the headings come from numpy, as in
  the reference.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba
from planner.fast.closest_approach import kernel_at

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _pair_steps_numba(cx, cy, hx, hy, w, ca, pb, contact, band):  # type: ignore[no-untyped-def]
        k_pairs, t_steps = ca.size, cx.shape[1]
        per_step = np.zeros((k_pairs, t_steps), dtype=np.float32)
        last = np.zeros(k_pairs, dtype=np.int64)
        for k in range(k_pairs):
            a, b = ca[k], pb[k]
            for t in range(t_steps):
                dx = cx[a, t] - hx[b, t]
                dy = cy[a, t] - hy[b, t]
                v = kernel_at(dx * dx + dy * dy, contact, band) * w[a, t]
                per_step[k, t] = v
                if v > 0.0:
                    last[k] = t + 1
        return per_step, last

    @numba.njit(cache=True, nogil=True)
    def _capped_max_numba(per_step, cutoff):  # type: ignore[no-untyped-def]
        out = np.zeros(per_step.shape[0], dtype=np.float32)
        for k in range(per_step.shape[0]):
            best = np.float32(0.0)
            for t in range(per_step.shape[1]):
                if t + 1 >= cutoff[k]:
                    break
                if per_step[k, t] > best:
                    best = per_step[k, t]
            out[k] = best
        return out


    @numba.njit(cache=True, nogil=True)
    def _reveal_steps(  # type: ignore[no-untyped-def]
        ca, pb, last, stop_steps, cand_xy, cos_h, sin_h, psi, occ_centre, occ_r2, wall_a, wall_s,
        lidar2, camera2, cos_fov, use_camera, check_every, t_steps,
    ):
        k = ca.size
        reveal = np.full(k, t_steps + 1, dtype=np.int64)
        h = occ_r2.size
        n_walls = wall_a.shape[0]
        for step in range(max(1, check_every), t_steps + 1, max(1, check_every)):
            s = step - 1
            any_active = False
            for q in range(k):
                if reveal[q] <= t_steps or not last[q] >= step + stop_steps[ca[q], s]:
                    continue
                any_active = True
                a, p = ca[q], pb[q]
                ex, ey = cand_xy[a, s, 0], cand_xy[a, s, 1]
                tx, ty = psi[p, s, 0], psi[p, s, 1]
                # Footprint (planner.footprint.Footprint.covers).
                dx, dy = tx - ex, ty - ey
                dist2 = dx * dx + dy * dy
                seen = dist2 <= lidar2
                if use_camera and not seen:
                    along = abs(dx * cos_h[a, s] + dy * sin_h[a, s])
                    seen = (dist2 <= camera2) and (along >= np.sqrt(dist2) * cos_fov)
                if not seen:
                    continue
                # Walls (planner.footprint.blocked_by_walls).
                rx, ry = tx - ex, ty - ey
                for w in range(n_walls):
                    sx, sy = wall_s[w, 0], wall_s[w, 1]
                    denom = rx * sy - ry * sx
                    if not abs(denom) > 1e-12:
                        continue
                    apx, apy = wall_a[w, 0] - ex, wall_a[w, 1] - ey
                    t = (apx * sy - apy * sx) / denom
                    u = (apx * ry - apy * rx) / denom
                    if t >= 0.0 and t <= 1.0 and u >= 0.0 and u <= 1.0:
                        seen = False
                        break
                if not seen or h == 0:
                    if seen:
                        reveal[q] = step
                    continue
                # Occluding humans along their mean paths (planner.critics.visibility_rho.reveal._sees, float32).
                u0, u1 = np.float32(ex - tx), np.float32(ey - ty)
                length2 = max(u0 * u0 + u1 * u1, np.float32(1e-9))
                for i in range(h):
                    ox = np.float32(occ_centre[i, s, 0] - tx)
                    oy = np.float32(occ_centre[i, s, 1] - ty)
                    al = ox * u0 + oy * u1
                    off2 = (ox * ox + oy * oy) - (al * al) / length2
                    if al > 0.0 and al < length2 and off2 < occ_r2[i]:
                        seen = False
                        break
                if seen:
                    reveal[q] = step
            if not any_active:
                break
        return reveal



def pair_steps(
    cx: np.ndarray, cy: np.ndarray, hx: np.ndarray, hy: np.ndarray, w: np.ndarray,
    ca: np.ndarray, pb: np.ndarray, contact_m: float, band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``planner.critics.visibility_rho.reveal.pair_steps_numpy`` compiled."""
    return _pair_steps_numba(cx, cy, hx, hy, w, ca, pb, np.float32(contact_m), np.float32(band_m))  # type: ignore[no-any-return]


def capped_max(per_step: np.ndarray, cutoff: np.ndarray) -> np.ndarray:
    """``planner.critics.visibility_rho.reveal.capped_max_numpy`` compiled."""
    return _capped_max_numba(per_step, np.asarray(cutoff, dtype=np.float64))  # type: ignore[no-any-return]


def reveal_steps(
    ca: np.ndarray, pb: np.ndarray, last: np.ndarray, stop_steps: np.ndarray,
    cand_xy: np.ndarray, cand_heading_rad: np.ndarray, psi_W: np.ndarray,
    occ_centre_W: np.ndarray, occ_radius_m: np.ndarray, wall_start_W: np.ndarray, wall_end_W: np.ndarray,
    lidar_range_m: float, camera_range_m: float, camera_half_fov_rad: float, check_every: int,
) -> np.ndarray:
    """``(K,)`` first check step (1..T) at which each pair's candidate sees its hypothetical human,
    ``T + 1`` when never: the reveal loop of ``planner.critics.visibility_rho.reveal.reveal_aware_risk``."""
    t_steps = cand_xy.shape[1]
    r32 = np.asarray(occ_radius_m, dtype=np.float32)
    centre = np.ascontiguousarray(occ_centre_W, dtype=float) if r32.size else np.zeros((0, t_steps, 2))
    return _reveal_steps(  # type: ignore[no-any-return]
        ca, pb, last, np.ascontiguousarray(stop_steps, dtype=float), np.ascontiguousarray(cand_xy, dtype=float),
        np.cos(cand_heading_rad), np.sin(cand_heading_rad), np.ascontiguousarray(psi_W, dtype=float),
        centre, r32 * r32,
        np.ascontiguousarray(wall_start_W, dtype=float).reshape(-1, 2),
        np.ascontiguousarray(wall_end_W - wall_start_W, dtype=float).reshape(-1, 2),
        float(lidar_range_m**2), float(camera_range_m**2), float(np.cos(camera_half_fov_rad)),
        bool(camera_range_m > lidar_range_m), int(check_every), int(t_steps),
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) the pair loops now, not inside the first timed tick."""
    xy = np.zeros((1, 2), dtype=np.float32)
    pair = np.zeros(1, dtype=np.int64)
    per_step, _ = pair_steps(xy, xy, xy, xy, xy, pair, pair, 0.5, 0.3)
    capped_max(per_step, np.ones(1))
