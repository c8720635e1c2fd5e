"""The robot's route: a polyline of waypoints from start to goal, and distances along it.

Each scenario gives the robot a route (``Scenario.route_W``). Progress,
"ahead" and lateral offsets are measured along it, so a bend is handled the
same way by every planner and baseline: the backend hands planners the route's
current target (``Route.target``) as ``Observation.goal_W`` and the whole
polyline as ``Observation.route_W``. A straight hallway's route is its start
and goal, whose target is always the goal: its episodes are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A waypoint short of the goal counts as passed this far before it along the route [m].
WAYPOINT_SWITCH_M = 1.5


@dataclass(frozen=True)
class RoutePoint:
    """Where a point lies relative to the route.

    Attributes:
        along_m: arc length of its projection from the route's start [m].
        lateral_m: signed offset from the route, positive on its left [m].
        segment: index of the segment it projects onto.
        tangent: ``(2,)`` unit direction of that segment.
    """

    along_m: float
    lateral_m: float
    segment: int
    tangent: np.ndarray


class Route:
    """A polyline of at least two distinct waypoints ``(K, 2)`` [m].

    Raises:
        ValueError: fewer than two points, or a zero-length segment.
    """

    def __init__(self, waypoints_W: np.ndarray | tuple[tuple[float, float], ...]) -> None:
        pts = np.asarray(waypoints_W, dtype=float).reshape(-1, 2)
        if len(pts) < 2:
            raise ValueError(f"a route needs at least two waypoints, got {len(pts)}")
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        if np.any(lengths < 1e-9):
            raise ValueError("route waypoints must be distinct")
        self.waypoints_W = pts
        self.waypoints_W.flags.writeable = False
        self._seg = seg
        self._lengths = lengths
        self._tangents = seg / lengths[:, None]
        self._starts_m = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length_m = float(self._starts_m[-1])

    @property
    def goal_W(self) -> np.ndarray:
        """``(2,)`` [m] the last waypoint."""
        return self.waypoints_W[-1].copy()

    def locate(self, xy_W: np.ndarray) -> RoutePoint:
        """Project a point ``(2,)`` [m] onto the nearest segment of the route."""
        p = np.asarray(xy_W, dtype=float).reshape(2)
        rel = p[None, :] - self.waypoints_W[:-1]
        t = np.clip(np.einsum("ij,ij->i", rel, self._tangents), 0.0, self._lengths)
        foot = self.waypoints_W[:-1] + t[:, None] * self._tangents
        k = int(np.argmin(np.linalg.norm(p[None, :] - foot, axis=1)))
        tan = self._tangents[k]
        lateral = float(tan[0] * rel[k, 1] - tan[1] * rel[k, 0])
        return RoutePoint(float(self._starts_m[k] + t[k]), lateral, k, tan.copy())

    def point_at(self, along_m: float) -> np.ndarray:
        """``(2,)`` [m] the route point ``along_m`` from the start (clamped to the ends)."""
        s = float(np.clip(along_m, 0.0, self.length_m))
        k = int(np.clip(np.searchsorted(self._starts_m, s, side="right") - 1, 0, len(self._lengths) - 1))
        result: np.ndarray = self.waypoints_W[k] + (s - self._starts_m[k]) * self._tangents[k]
        return result

    def target(self, xy_W: np.ndarray) -> np.ndarray:
        """``(2,)`` [m] the first waypoint more than ``WAYPOINT_SWITCH_M`` ahead of the point's projection.

        The goal itself once every earlier waypoint is passed; on a two-point
        route always the goal (the same array values as the goal, exactly).
        """
        if len(self.waypoints_W) == 2:
            return self.goal_W
        along = self.locate(xy_W).along_m
        ahead = np.flatnonzero(self._starts_m[1:-1] > along + WAYPOINT_SWITCH_M)
        k = int(ahead[0]) + 1 if len(ahead) else len(self.waypoints_W) - 1
        return self.waypoints_W[k].copy()
