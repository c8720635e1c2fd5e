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
    lookahead_m: float | np.ndarray,
    margin_mps: float,
    pass_gap_m: float = 0.15,
) -> tuple[np.ndarray, np.ndarray]:
    """Lateral targets ``(N,)`` [m] and which humans are overtaking the robot ``(N,)``.

    A human whose way ahead (within ``lookahead_m``, laterally within both
    radii plus ``pass_gap_m - 0.05``) holds a body standing or moving their way more than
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
        lookahead_m: how far ahead a slower body counts [m] (or ``(N, M)``, per pair).
        margin_mps: how much slower than the desired speed it must be [m/s].
        pass_gap_m: surface gap aimed for beside the body passed [m]; the body
            blocks while laterally within both radii plus ``pass_gap_m - 0.05``.
    """
    n = len(lanes_y_m)
    d = directions[:, None]
    ahead = -pairs.dx_m * d
    along = pairs.others_vx_mps[None, :] * d
    # Standing or walking the same way, but slower (oncoming people are met by keeping right).
    slower = (along > -ONCOMING_MPS) & (along < desired_speeds_mps[:, None] - margin_mps)
    block = (ahead > 0) & (ahead < lookahead_m) & (np.abs(pairs.dy_m) < pairs.reach_m + (pass_gap_m - 0.05)) & slower
    rows = np.flatnonzero(block.any(axis=1) & active)
    target = lanes_y_m.copy()
    by_robot = np.zeros(n, dtype=bool)
    if len(rows) == 0:
        return target, by_robot
    j = np.argmin(np.where(block[rows], ahead[rows], np.inf), axis=1)
    side = directions[rows]
    offset = pairs.reach_m[rows, j] + pass_gap_m
    limit = half_width_m - radii_m[rows]
    oy = pairs.others_y_m
    left = oy[j] + side * offset
    right = oy[j] - side * offset
    want = np.where(np.abs(left) <= limit, left, np.where(np.abs(right) <= limit, right, lanes_y_m[rows]))
    target[rows] = want
    if pairs.with_robot:
        by_robot[rows] = (j == n) & (want != lanes_y_m[rows])
    return target, by_robot


#: Rear walker behaviours (``CrowdParams.rear_walkers``): ``legacy`` (overtaking alone, the
#: behaviour before issue 17), ``yield`` (slow and swerve when closing in from behind, fitted to
#: ETH/UCY), ``blind`` (the stress arm: never yield to the robot from behind).
REAR_WALKERS = ("legacy", "yield", "blind")
#: Time to contact at which a closing walker starts adjusting (ETH/UCY p50,
#: ``training.rear_approach``; the predictor's ``planner.prediction.rear_yield`` uses the same) [s].
YIELD_ONSET_TTC_S = 4.9
#: Centre gap a slowing walker keeps behind the body ahead, beyond both radii (ETH/UCY p25 of
#: the smallest centre gap, 1.0 m, less two 0.3 m radii) [m].
YIELD_KEEP_SURFACE_M = 0.4
#: Share of walkers who swerve early, the rest slow first (ETH/UCY: 0.323 / (0.474 + 0.323)) [-].
YIELD_SWERVE_SHARE = 0.41


def rear_yield_speeds(
    pairs: Pairs,
    directions: np.ndarray,
    desired_speeds_mps: np.ndarray,
    velocities_W: np.ndarray,
    active: np.ndarray,
    onset_ttc_s: float = YIELD_ONSET_TTC_S,
    keep_surface_m: float = YIELD_KEEP_SURFACE_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Caps ``(N,)`` [m/s] on the along-hallway speed of walkers closing in on a slower body, and who yields to the robot.

    A walker with a body ahead in their corridor (laterally within both radii
    plus 0.1 m), standing or walking their way slower than they walk, wants at
    most ``v_ahead + (surface gap - keep_surface_m) / onset_ttc_s`` along the
    hallway (never below 0; inf when nothing is ahead): they start slowing when their time
    to close the gap down to ``keep_surface_m`` is ``onset_ttc_s``, and settle
    at that gap behind it, as the ETH/UCY followers do.

    Args:
        pairs: geometry of every human against every other body.
        directions: ``(N,)`` +1 or -1.
        desired_speeds_mps: ``(N,)`` [m/s].
        velocities_W: ``(N, 2)`` [m/s] current velocities.
        active: ``(N,)`` which slots are walking.
        onset_ttc_s: time to contact at which the slowing starts [s].
        keep_surface_m: surface gap kept behind the body ahead [m].
    """
    d = directions[:, None]
    ahead = -pairs.dx_m * d
    along = pairs.others_vx_mps[None, :] * d
    want = desired_speeds_mps[:, None]
    in_corridor = np.abs(pairs.dy_m) < pairs.reach_m + 0.1
    closing = (ahead > 0) & in_corridor & (along > -ONCOMING_MPS) & (along < want)
    gap = ahead - pairs.reach_m
    cap = np.where(closing, np.maximum(along, 0.0) + (gap - keep_surface_m) / onset_ttc_s, np.inf)
    j = np.argmin(cap, axis=1)
    lowest = np.where(active, np.maximum(cap[np.arange(len(j)), j], 0.0), np.inf)
    by_robot = np.zeros(len(j), dtype=bool)
    if pairs.with_robot:
        by_robot = active & (j == pairs.dx_m.shape[1] - 1) & (lowest < desired_speeds_mps)
    return lowest, by_robot


def capped_drive(
    desired_speeds_mps: np.ndarray, desired_directions: np.ndarray, directions: np.ndarray, along_cap_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Desired speeds ``(N,)`` [m/s] and unit directions ``(N, 2)`` with the along-hallway part capped.

    The sideways part of ``v0 e`` is kept, so a walker who slows behind a body
    can still step aside to pass it.

    Args:
        desired_speeds_mps: ``(N,)`` [m/s] v0.
        desired_directions: ``(N, 2)`` unit e.
        directions: ``(N,)`` +1 or -1.
        along_cap_mps: ``(N,)`` [m/s] most speed along the walking direction (inf: none).
    """
    v = desired_speeds_mps[:, None] * desired_directions
    along = v[:, 0] * directions
    capped = np.minimum(along, along_cap_mps)
    v[:, 0] = np.where(along > along_cap_mps, capped * directions, v[:, 0])
    speed = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
    e = np.where(speed[:, None] > 1e-9, v / np.maximum(speed, 1e-9)[:, None], desired_directions)
    return speed, e


def early_swervers(ids: np.ndarray, share: float = YIELD_SWERVE_SHARE) -> np.ndarray:
    """``(N,)`` which walkers swerve early (a fixed ``share`` of ids, the same walker every step)."""
    return np.asarray((ids * 0.6180339887) % 1.0 < share)


def swerve_lookahead_m(
    pairs: Pairs,
    desired_speeds_mps: np.ndarray,
    directions: np.ndarray,
    swervers: np.ndarray,
    lookahead_m: float,
    onset_ttc_s: float = YIELD_ONSET_TTC_S,
) -> np.ndarray:
    """``(N, M)`` [m] how far ahead each other body makes each walker overtake it.

    Early swervers pick a side once their time to contact with the body (at
    the speed they want to walk) is ``onset_ttc_s`` (a walker at 3 m/s behind one at 1 m/s: ~10 m before),
    the others at ``lookahead_m`` (they slow first and pass once close).
    """
    closing = np.maximum(desired_speeds_mps[:, None] - pairs.others_vx_mps[None, :] * directions[:, None], 0.0)
    early = np.maximum(lookahead_m, closing * onset_ttc_s)
    return np.where(swervers[:, None], early, lookahead_m)


def behind_robot(pairs: Pairs, directions: np.ndarray) -> np.ndarray:
    """``(N,)`` which humans have the robot ahead of them (none without a robot)."""
    if not pairs.with_robot:
        return np.zeros(pairs.humans, dtype=bool)
    return np.asarray(-pairs.dx_m[:, -1] * directions > 0.0)
