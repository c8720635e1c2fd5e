"""A recording's annotated field: the space its people were annotated in, as a convex polygon grown by a margin.

The ETH/UCY recordings annotate people only inside the camera's ground
footprint, a convex quadrilateral. ``annotated_field`` takes the convex hull of
every annotated position of a file (the smallest convex set known to lie in
that footprint) and grows it outward by a margin. The protocol variant
``unseen-field/1`` of ``peekpass socnav`` (docs/SOCNAV.md) makes everything
outside this field unseen space for the robot's sensors (``sim.backend``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError


@dataclass(frozen=True)
class AnnotatedField:
    """A convex polygon grown by ``margin_m``: the points within ``margin_m`` of it.

    Attributes:
        vertices_W: ``((x, y), ...)`` [m] the polygon's corners, counter-clockwise.
        margin_m: how far the field reaches beyond the polygon [m] (>= 0).
    """

    vertices_W: tuple[tuple[float, float], ...]
    margin_m: float

    def __post_init__(self) -> None:
        if len(self.vertices_W) < 3:
            raise ValueError(f"a field needs at least 3 corners, got {len(self.vertices_W)}")
        if not self.margin_m >= 0.0:
            raise ValueError(f"the field margin must be >= 0 m, got {self.margin_m}")

    def distance_m(self, xy_W: np.ndarray) -> np.ndarray:
        """Distance [m] of points ``(..., 2)`` from the polygon (0 inside it)."""
        p = np.asarray(xy_W, dtype=float)
        x, y = p[..., 0].ravel(), p[..., 1].ravel()
        gap = np.full(x.shape, np.inf)
        inside = np.ones(x.shape, dtype=bool)
        corners = self.vertices_W
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
            ex, ey = bx - ax, by - ay
            rx, ry = x - ax, y - ay
            t = np.clip((rx * ex + ry * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            gap = np.minimum(gap, np.hypot(rx - t * ex, ry - t * ey))
            # Inside a counter-clockwise convex polygon every edge has the point on its left.
            inside &= ex * ry - ey * rx >= 0.0
        out: np.ndarray = np.where(inside, 0.0, gap).reshape(p.shape[:-1])
        return out

    def contains(self, xy_W: np.ndarray) -> np.ndarray:
        """Whether points ``(..., 2)`` [m] lie in the field (within ``margin_m`` of the polygon)."""
        inside: np.ndarray = self.distance_m(xy_W) <= self.margin_m + 1e-9
        return inside


def annotated_field(xy_W: np.ndarray, margin_m: float) -> AnnotatedField:
    """The convex hull of the points ``(N, 2)`` [m], grown by ``margin_m``.

    Raises:
        ValueError: fewer than three points not on one line.
    """
    pts = np.asarray(xy_W, dtype=float).reshape(-1, 2)
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        raise ValueError(f"no annotated field: {len(pts)} positions span no area") from None
    corners = pts[hull.vertices]  # counter-clockwise for 2-D hulls
    return AnnotatedField(tuple((float(x), float(y)) for x, y in corners), float(margin_m))
