"""What one scan shows at a body's place: something there, nothing there, hidden, or out of range.

A scan is read in polar form around its scanner (``ScanPolar``). For a body of
radius ``r`` at distance ``d``, the rays within half its angular half-width
decide (``places``):

- ``"seen"``: some such ray ends at the body's place (``d - r - HIDDEN_MARGIN_M <= range
  <= d + r``): something is there;
- ``"hidden"``: every such ray ends short of it (``range < d - r - HIDDEN_MARGIN_M``):
  something nearer blocks the view, no detector could see a body there;
- ``"empty"``: otherwise: none ends there and some reach past it (a ray through a
  body's middle would have stopped at it), so the body is not there, though it may
  be a step away in the shadow of what blocks the other rays;
- ``"beyond"``: the body would be out of the scanner's range;
- ``"unknown"``: the body would be at the scanner.

``shadow_place`` is the negative information of a missed body: when its
predicted place is seen empty but a place a short way across the line of
sight is hidden, the body is more likely in that shadow (it went behind
something) than gone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a return this much nearer than a body's front hides the body [m]
HIDDEN_MARGIN_M = 0.15


@dataclass(frozen=True)
class ScanPolar:
    """One scan around its scanner.

    Attributes:
        sensor_W: ``(2,)`` [m] the scanner's position.
        bearing_rad: ``(N,)`` bearing of each return from the scanner [rad].
        range_m: ``(N,)`` distance of each return from the scanner [m].
    """

    sensor_W: np.ndarray
    bearing_rad: np.ndarray
    range_m: np.ndarray

    @staticmethod
    def of(sensor_W: np.ndarray, points_W: np.ndarray) -> ScanPolar:
        """The scan of returns ``points_W`` ``(N, 2)`` [m] taken from ``sensor_W`` ``(2,)`` [m]."""
        sensor = np.asarray(sensor_W, dtype=float).reshape(2)
        rel = np.asarray(points_W, dtype=float).reshape(-1, 2) - sensor
        return ScanPolar(sensor, np.arctan2(rel[:, 1], rel[:, 0]), np.hypot(rel[:, 0], rel[:, 1]))


def places(scan: ScanPolar, xy_W: np.ndarray, radius_m: float, range_m: float) -> list[str]:
    """What the scan shows at each body place ``xy_W`` ``(K, 2)`` [m] (module docstring), in order."""
    rel = np.asarray(xy_W, dtype=float).reshape(-1, 2) - scan.sensor_W
    d = np.hypot(rel[:, 0], rel[:, 1])
    out: list[str] = []
    for k in range(len(rel)):
        if d[k] + radius_m >= range_m:
            out.append("beyond")
            continue
        if d[k] <= radius_m:
            out.append("unknown")
            continue
        half = 0.5 * float(np.arcsin(radius_m / d[k]))
        off = (scan.bearing_rad - float(np.arctan2(rel[k, 1], rel[k, 0])) + np.pi) % (2 * np.pi) - np.pi
        ranges = scan.range_m[np.abs(off) <= half]
        short = ranges < d[k] - radius_m - HIDDEN_MARGIN_M
        if np.any(~short & (ranges <= d[k] + radius_m)):
            out.append("seen")
        elif len(ranges) and np.all(short):
            out.append("hidden")
        else:
            out.append("empty")
    return out


def shadow_place(
    scan: ScanPolar, xy_W: np.ndarray, radius_m: float, range_m: float, max_shift_m: float, step_m: float = 0.05,
) -> np.ndarray | None:
    """The hidden place nearest ``xy_W`` ``(2,)`` [m] across its line of sight, within ``max_shift_m``.

    Candidates lie on the circle of the body's distance from the scanner (the same
    range, another bearing), ``step_m`` apart in arc length, nearest first; the first
    whose place is ``"hidden"`` is returned (``(2,)`` [m]), None when none is.
    """
    rel = np.asarray(xy_W, dtype=float).reshape(2) - scan.sensor_W
    d = float(np.hypot(*rel))
    if d <= radius_m or max_shift_m <= 0.0:
        return None
    n = int(np.floor(max_shift_m / step_m + 1e-9))
    if n < 1:
        return None
    arcs = np.repeat(np.arange(1, n + 1) * step_m, 2) * np.tile([1.0, -1.0], n)
    angles = float(np.arctan2(rel[1], rel[0])) + arcs / d
    candidates = scan.sensor_W + d * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for xy in candidates:
        if places(scan, xy[None, :], radius_m, range_m)[0] == "hidden":
            return np.asarray(xy, dtype=float)
    return None
