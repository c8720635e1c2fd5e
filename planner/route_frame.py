"""The robot's route as a local frame: along-route direction, lateral offset, distance left.

When the backend gives a bent route (``Observation.route_W``), planners that
reason in "ahead" and "lateral" terms (the ``follow`` baseline's lane and its
corridor ahead) measure them against the route segment the robot is on, so a
bend is handled like a straight hallway. Without a route the frame is the
hallway's own +-x axis, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import Observation

#: The robot takes the next segment's frame this far before the waypoint between them [m]
#: (``sim.route.WAYPOINT_SWITCH_M`` on the simulator's side).
SWITCH_M = 1.5


@dataclass(frozen=True)
class RouteFrame:
    """The frame of the route segment nearest the robot.

    Attributes:
        tangent: ``(2,)`` unit direction along the route.
        normal: ``(2,)`` unit direction to the route's left.
        lateral_m: robot's signed offset from the segment, positive to its left [m].
        remaining_m: distance left along the route to its end [m].
    """

    tangent: np.ndarray
    normal: np.ndarray
    lateral_m: float
    remaining_m: float


def route_frame(route_W: np.ndarray, xy_W: np.ndarray) -> RouteFrame:
    """Frame of the segment of ``route_W`` ``(K, 2)`` [m] nearest the point ``xy_W`` ``(2,)`` [m]."""
    pts = np.asarray(route_W, dtype=float)
    p = np.asarray(xy_W, dtype=float)
    seg = np.diff(pts, axis=0)
    lengths = np.maximum(np.linalg.norm(seg, axis=1), 1e-12)
    tangents = seg / lengths[:, None]
    rel = p[None, :] - pts[:-1]
    t = np.clip(np.einsum("ij,ij->i", rel, tangents), 0.0, lengths)
    foot = pts[:-1] + t[:, None] * tangents
    nearest = int(np.argmin(np.linalg.norm(p[None, :] - foot, axis=1)))
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    along = float(starts[nearest] + t[nearest])
    # The segment whose end is more than SWITCH_M ahead: turn before the corner, not at it.
    later = np.flatnonzero(starts[1:] > along + SWITCH_M)
    k = int(later[0]) if len(later) else len(lengths) - 1
    k = max(k, nearest)
    tan = tangents[k]
    normal = np.array([-tan[1], tan[0]])
    lateral = float(rel[k] @ normal)
    remaining = float(starts[-1] - along)
    return RouteFrame(tan.copy(), normal, lateral, remaining)


def route_tangent(obs: Observation) -> np.ndarray:
    """``(2,)`` unit "ahead" direction at the robot: its route's frame, else towards the goal, else its heading."""
    xy = obs.robot.position_W
    if obs.route_W is not None:
        return route_frame(obs.route_W, xy).tangent
    if obs.goal_W is not None:
        d = np.asarray(obs.goal_W, dtype=float) - xy
        n = float(np.hypot(*d))
        if n > 1e-9:
            return np.asarray(d / n, dtype=float)
    th = obs.robot.theta_rad
    return np.array([np.cos(th), np.sin(th)])


def rear_tracks(obs: Observation) -> np.ndarray:
    """``(H,)`` bool: which of ``obs.tracks`` are behind the robot along ``route_tangent``."""
    if not obs.tracks:
        return np.zeros(0, dtype=bool)
    tangent = route_tangent(obs)
    rel = np.array([t.position_W for t in obs.tracks], dtype=float) - obs.robot.position_W
    return np.asarray(rel @ tangent < 0.0)
