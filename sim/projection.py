"""Hard constraints of the crowd: separate overlapping bodies, keep everyone inside walls and out of boxes.

The social force of Helbing & Molnár ("Social force model for pedestrian
dynamics", Phys. Rev. E 51, 1995) repels but does not forbid overlaps; after
each Euler step ``sim.crowd.Crowd`` projects positions back to a feasible
set. This is the numpy reference; ``sim.fast.projection.project_straight`` is
its compiled twin for the straight hallway without boxes (bit-identical).
"""

from __future__ import annotations

import numpy as np

from sim.world import Hallway


def project(
    positions_W: np.ndarray,
    radii_m: np.ndarray,
    active: np.ndarray,
    hallway: Hallway,
    i: np.ndarray,
    j: np.ndarray,
    robot_xy_W: np.ndarray | None,
    robot_radius_m: float,
    tolerance_m: float,
    iterations: int,
) -> None:
    """Separate overlapping bodies and clamp inside walls (hard constraints), in place.

    Jacobi passes over the candidate pairs ``(i[k], j[k])``: each overlapping
    pair moves apart by half the overlap each; the robot does not yield, so
    a human it overlaps moves the whole overlap. Passes stop when nothing
    overlaps by more than ``tolerance_m``.

    Args:
        positions_W: ``(N, 2)`` [m] human centres, moved in place.
        radii_m: ``(N,)`` [m] body radii.
        active: ``(N,)`` walking slots.
        hallway: walls and boxes.
        i, j: ``(K,)`` candidate pairs.
        robot_xy_W: ``(2,)`` [m] robot centre, or None.
        robot_radius_m: robot body radius [m].
        tolerance_m: overlap left after which passes stop [m].
        iterations: most passes.
    """
    pos = positions_W
    act = active
    r = radii_m
    n = len(r)
    h = hallway.half_width_m
    tol = tolerance_m
    reach = r[i] + r[j]
    boxes = len(hallway.boxes) > 0
    straight = hallway.straight
    for _ in range(iterations):
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        dist = np.maximum(np.sqrt(dx * dx + dy * dy), 1e-9)
        overlap = reach - dist
        if robot_xy_W is not None:
            rx = pos[:, 0] - robot_xy_W[0]
            ry = pos[:, 1] - robot_xy_W[1]
            rd = np.maximum(np.sqrt(rx * rx + ry * ry), 1e-9)
            ov = np.where(act, r + robot_radius_m - rd, 0.0)
        else:
            ov = np.zeros(n)
        worst = max(float(overlap.max()) if overlap.size else 0.0, float(ov.max()) if n else 0.0)
        if worst <= tol and not boxes:
            break
        push = np.where(overlap > 0, 0.5 * overlap / dist, 0.0)
        px, py = push * dx, push * dy
        pos[:, 0] += np.bincount(i, px, n) - np.bincount(j, px, n)
        pos[:, 1] += np.bincount(i, py, n) - np.bincount(j, py, n)
        hit = ov > 0
        if np.any(hit):
            pos[hit, 0] += ov[hit] * rx[hit] / rd[hit]
            pos[hit, 1] += ov[hit] * ry[hit] / rd[hit]
        if boxes:
            push_out_of_boxes(pos, r, act, hallway)
        if straight:
            np.clip(pos[:, 1], -h + r, h - r, out=pos[:, 1])
        else:
            hallway.push_inside(pos, r, act)
        if worst <= tol:
            break
    if straight:
        np.clip(pos[:, 1], -h + r, h - r, out=pos[:, 1])
    else:
        hallway.push_inside(pos, r, act)


def push_out_of_boxes(positions_W: np.ndarray, radii_m: np.ndarray, active: np.ndarray, hallway: Hallway) -> None:
    """Move active humans overlapping a box out along its nearest point's normal, in place.

    A centre inside a box leaves through the nearer of its two long sides.
    """
    pos = positions_W
    near = hallway.nearest_box_points(pos)
    d = pos[:, None, :] - near
    dist = np.linalg.norm(d, axis=-1)
    for b in range(near.shape[1]):
        inside = dist[:, b] < 1e-9
        ov = radii_m - dist[:, b]
        hit = (ov > 0) & ~inside & active
        pos[hit] += (ov[hit] / dist[hit, b])[:, None] * d[hit, b]
        if np.any(inside & active):
            x_min, y_min, x_max, y_max = hallway.boxes[b]
            for i in np.flatnonzero(inside & active):
                # Centre inside the box: leave through the nearest side.
                gaps = [pos[i, 1] - y_min, y_max - pos[i, 1]]
                pos[i, 1] = y_min - radii_m[i] if gaps[0] < gaps[1] else y_max + radii_m[i]
