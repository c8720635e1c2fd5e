"""Where each human of the crowd wants to walk: lanes, detours round boxes, overtaking.

The driving term of Helbing & Molnár's social force, "Social force model for
pedestrian dynamics" (Phys. Rev. E 51, 1995), relaxes a human's velocity
towards ``v0 e``. This module chooses the unit desired direction ``e``: towards
the human's exit end, tilted towards a lateral target. The target is the
human's lane centre (keep right in two-way traffic, which is what makes lanes
form), moved by two rules that forces alone do not give:

- **detour**: a box squarely in the lane makes the human aim past its roomier
  side (forces alone leave them stuck in front of it);
- **overtaking**: a standing or slower same-way body ahead (a human or the
  robot) makes the human aim beside it, on its left, the passing side in
  keep-right traffic (forces alone have them press into it from behind).

All functions are vectorised over the ``N`` human slots and pure: they read
arrays and return new ones. ``sim.crowd.Crowd`` calls them once a step.
"""

from __future__ import annotations

import numpy as np

from sim.forces import Pairs
from sim.world import Hallway

#: A body coming towards a human faster than this is oncoming, not overtaken [m/s].
ONCOMING_MPS = 0.3
#: How far ahead a box makes a human pick a side to pass it [m].
DETOUR_LOOKAHEAD_M = 3.0


def desired_directions(
    positions_W: np.ndarray, directions: np.ndarray, target_y_m: np.ndarray, lane_gain_per_m: float
) -> np.ndarray:
    """Unit desired directions ``(N, 2)``: towards the exit end, tilted to a lateral target.

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        directions: ``(N,)`` +1 (walking to +x) or -1.
        target_y_m: ``(N,)`` [m] lateral position each human steers to.
        lane_gain_per_m: lateral tilt per metre off the target [1/m].
    """
    e = np.empty_like(positions_W)
    e[:, 0] = directions
    e[:, 1] = lane_gain_per_m * (target_y_m - positions_W[:, 1])
    e /= np.sqrt(e[:, 0] ** 2 + e[:, 1] ** 2)[:, None]
    return e


def detour_lanes(
    positions_W: np.ndarray, radii_m: np.ndarray, directions: np.ndarray, lane_y_m: np.ndarray, hallway: Hallway
) -> np.ndarray:
    """Lane centres ``(N,)`` [m], moved beside any box that blocks a human's way in the next few metres.

    Like a person choosing a side, a human aims past the side of the box with
    more room (the box's top side on a tie).

    Args:
        positions_W: ``(N, 2)`` [m] human centres.
        radii_m: ``(N,)`` [m] body radii.
        directions: ``(N,)`` +1 or -1.
        lane_y_m: ``(N,)`` [m] lane centres.
        hallway: the walls and boxes.
    """
    pos, r = positions_W, radii_m
    boxes = hallway.boxes
    h = hallway.half_width_m
    ahead = np.where(directions[:, None] > 0, boxes[None, :, 0] - pos[:, 0:1], pos[:, 0:1] - boxes[None, :, 2])
    behind_end = np.where(directions[:, None] > 0, boxes[None, :, 2] - pos[:, 0:1], pos[:, 0:1] - boxes[None, :, 0])
    soon = (ahead < DETOUR_LOOKAHEAD_M) & (behind_end > -r[:, None])
    margin = r[:, None] + 0.1
    lane = lane_y_m[:, None]
    blocks = soon & (boxes[None, :, 1] - margin < lane) & (lane < boxes[None, :, 3] + margin)
    target = lane_y_m.copy()
    if not blocks.any():
        return target
    room_above = h - boxes[:, 3]
    room_below = boxes[:, 1] + h
    above = np.broadcast_to(boxes[None, :, 3] + margin, blocks.shape)
    below = np.broadcast_to(boxes[None, :, 1] - margin, blocks.shape)
    side = np.where((room_above >= room_below)[None, :], above, below)
    i, b = np.nonzero(blocks)
    target[i] = side[i, b]
    return target


def overtake_targets(
    lanes_y_m: np.ndarray,
    pairs: Pairs,
    directions: np.ndarray,
    desired_speeds_mps: np.ndarray,
    active: np.ndarray,
    radii_m: np.ndarray,
    half_width_m: float,
    lookahead_m: float,
    margin_mps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Lateral targets ``(N,)`` [m] and which humans are overtaking the robot ``(N,)``.

    A human whose way ahead (within ``lookahead_m``, laterally within both
    radii plus 0.1 m) holds a body standing or moving their way more than
    ``margin_mps`` slower than they want to walk aims to pass the nearest such
    body on its left, or on its right when the left does not fit, or keeps
    their lane when neither does.

    Args:
        lanes_y_m: ``(N,)`` [m] lane centres (after detours).
        pairs: geometry of every human against every other body.
        directions: ``(N,)`` +1 or -1.
        desired_speeds_mps: ``(N,)`` [m/s].
        active: ``(N,)`` which slots are walking (not waiting to re-enter).
        radii_m: ``(N,)`` [m] body radii.
        half_width_m: half the hallway width [m].
        lookahead_m: how far ahead a slower body counts [m].
        margin_mps: how much slower than the desired speed it must be [m/s].
    """
    n = len(lanes_y_m)
    d = directions[:, None]
    ahead = -pairs.dx_m * d
    along = pairs.others_vx_mps[None, :] * d
    # Standing or walking the same way, but slower (oncoming people are met by keeping right).
    slower = (along > -ONCOMING_MPS) & (along < desired_speeds_mps[:, None] - margin_mps)
    block = (ahead > 0) & (ahead < lookahead_m) & (np.abs(pairs.dy_m) < pairs.reach_m + 0.1) & slower
    rows = np.flatnonzero(block.any(axis=1) & active)
    target = lanes_y_m.copy()
    by_robot = np.zeros(n, dtype=bool)
    if len(rows) == 0:
        return target, by_robot
    j = np.argmin(np.where(block[rows], ahead[rows], np.inf), axis=1)
    side = directions[rows]
    offset = pairs.reach_m[rows, j] + 0.15
    limit = half_width_m - radii_m[rows]
    oy = pairs.others_y_m
    left = oy[j] + side * offset
    right = oy[j] - side * offset
    want = np.where(np.abs(left) <= limit, left, np.where(np.abs(right) <= limit, right, lanes_y_m[rows]))
    target[rows] = want
    if pairs.with_robot:
        by_robot[rows] = (j == n) & (want != lanes_y_m[rows])
    return target, by_robot
