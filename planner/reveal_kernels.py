"""Compiled reveal checks of the visibility-aware rho (the fast path of ``planner.reveal_risk``).

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV), as extended in
``planner.reveal_risk``: a hypothetical human costs a candidate only until
the candidate's own sensor footprint would have seen it early enough to stop.
The reference finds, for every close (candidate, hypothetical human) pair, the
first check step at which the candidate sees it, one numpy pass over all
still-hidden pairs per check step. This loop does the same passes pair by
pair with the reference's arithmetic (float64 footprint and wall tests, the
float32 occluding-disc test), without the per-step temporaries; cos and sin
of the headings come from numpy, as in the reference.
"""

from __future__ import annotations

import numpy as np

from planner.pair_kernels import numba

if numba is not None:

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
                # Occluding humans along their mean paths (planner.reveal_risk._sees, float32).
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


def reveal_steps(
    ca: np.ndarray, pb: np.ndarray, last: np.ndarray, stop_steps: np.ndarray,
    cand_xy: np.ndarray, cand_heading_rad: np.ndarray, psi_W: np.ndarray,
    occ_centre_W: np.ndarray, occ_radius_m: np.ndarray, wall_start_W: np.ndarray, wall_end_W: np.ndarray,
    lidar_range_m: float, camera_range_m: float, camera_half_fov_rad: float, check_every: int,
) -> np.ndarray:
    """``(K,)`` first check step (1..T) at which each pair's candidate sees its hypothetical human,
    ``T + 1`` when never: the reveal loop of ``planner.reveal_risk.reveal_aware_risk``."""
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
