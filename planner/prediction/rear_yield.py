"""Rear-yield model: humans closing in on the robot from behind slow or swerve, as people do.

A predictor extrapolates a fast human behind the robot straight through it;
the planner then expects a rear-end collision and dodges (the "rear-end
panic" of Sharma & How, "Look Before You Leap", §V). Real pedestrians adjust
when they close in on a slower walker from behind. Measured on ETH/UCY
(``training.rear_approach``, docs/PREDICTOR.md "Rear approaches"): of 1779
rear approaches 47 % slow down, 32 % swerve, 20 % do neither within 4.8 s;
the adjustment starts at a median time to contact of 4.9 s (p25 2.9 s); a
swerve moves the follower a median 1.2 m sideways; the smallest centre gap
kept is 1.0 m at p25.

This module rewrites the samples of every tracked human who is behind the
robot (along the route tangent), inside or beside its corridor and closing
in on it:

- a ``SWERVE_SHARE`` of the samples (the measured swerve share of those who
  adjust) moves sideways to ``SWERVE_OFFSET_M`` off the robot's line (never
  closer than the human is now) on the side the human is on
  (the robot's left on a tie, the passing side in keep-right traffic), ramped
  over ``ONSET_TTC_S`` from the step the sample's time to contact falls to
  ``ONSET_TTC_S``, so the swerve is complete when it would have reached the
  robot;
- every sample still in the robot's corridor keeps its centre gap behind the
  robot's path: its along-route speed is at most
  ``v_robot + (gap - KEEP_GAP_M) / ONSET_TTC_S`` (zero or more, never above
  the sample's own), which starts slowing it exactly when its time to reach
  ``KEEP_GAP_M`` is ``ONSET_TTC_S`` and settles at ``KEEP_GAP_M``. The
  robot's path is its braking path at the planner's braking limit: the
  prediction cannot depend on the candidate, and a yielding human keeps
  their clearance whatever the robot does, braking included.

Samples of every other human are returned untouched (the same array values).
So are those of a closing human who is due to have adjusted and has not
(``not_yielding``: nearer than ``DUE_TTC_S``, the time to contact by which 90 %
of the measured followers had adjusted, with no slow-down or swerve in the
last ``LOOKBACK_S``): someone who does not yield is predicted as the
predictor says.
"""

from __future__ import annotations

import numpy as np

#: Rear models by name: ``none`` leaves predictions as they are, ``yield`` applies this module.
REAR_MODELS = ("none", "yield")
#: Time to contact at which a closing follower starts adjusting (ETH/UCY p50) [s].
ONSET_TTC_S = 4.9
#: Share of adjusting followers who swerve rather than slow (ETH/UCY: 0.323 / (0.474 + 0.323)) [-].
SWERVE_SHARE = 0.41
#: Sideways displacement of a swerve (ETH/UCY p50) [m].
SWERVE_OFFSET_M = 1.2
#: Centre gap a slowing follower keeps behind the one ahead (ETH/UCY p25 of the smallest gap) [m].
KEEP_GAP_M = 1.0
#: A human counts as closing in when faster along the route than the robot by more than this [m/s].
MIN_CLOSING_MPS = 0.0
#: Human body radius assumed for the corridor [m].
HUMAN_RADIUS_M = 0.3
#: Extra lateral room of the corridor beyond both bodies [m].
CORRIDOR_MARGIN_M = 0.1
#: Humans this far beyond the corridor (overtaking beside the robot) are modelled too [m].
BESIDE_MARGIN_M = 0.6
#: Time to contact by which 90 % of the ETH/UCY followers who adjust have started (p10) [s]:
#: a closing human who is nearer than this and has shown no adjustment is not yielding.
DUE_TTC_S = 1.7
#: How far back the track is read for an adjustment [s].
LOOKBACK_S = 1.5
#: A drop of the along-route speed by this fraction of the recent top marks a slow-down (as measured) [-].
SLOW_FRACTION = 0.15
#: Speed across the route above this marks a swerve (as measured) [m/s].
SWERVE_MPS = 0.3


def closing_rear(
    positions_W: np.ndarray,
    velocities_W: np.ndarray,
    robot_xy_W: np.ndarray,
    robot_velocity_W: np.ndarray,
    tangent: np.ndarray,
    robot_radius_m: float,
) -> np.ndarray:
    """``(H,)`` which humans are behind the robot, in or beside its corridor and closing in on it.

    Beside: up to ``BESIDE_MARGIN_M`` past the corridor, so a human overtaking
    the robot is predicted to keep the room they have.

    Args:
        positions_W: ``(H, 2)`` [m] tracked positions.
        velocities_W: ``(H, 2)`` [m/s] tracked velocities.
        robot_xy_W: ``(2,)`` [m].
        robot_velocity_W: ``(2,)`` [m/s].
        tangent: ``(2,)`` unit along-route direction.
        robot_radius_m: [m].
    """
    normal = np.array([-tangent[1], tangent[0]])
    rel = np.asarray(positions_W, dtype=float).reshape(-1, 2) - robot_xy_W
    along = rel @ tangent
    lateral = rel @ normal
    closing = np.asarray(velocities_W, dtype=float).reshape(-1, 2) @ tangent - float(robot_velocity_W @ tangent)
    reach = robot_radius_m + HUMAN_RADIUS_M + CORRIDOR_MARGIN_M + BESIDE_MARGIN_M
    return np.asarray((along < 0.0) & (np.abs(lateral) < reach) & (closing > MIN_CLOSING_MPS))


def not_yielding(
    histories_W: np.ndarray,
    dt_s: float,
    robot_xy_W: np.ndarray,
    robot_velocity_W: np.ndarray,
    tangent: np.ndarray,
    robot_radius_m: float,
) -> np.ndarray:
    """``(H,)`` humans closing in on the robot who are due to have adjusted and have not.

    Due: their time to contact at today's speeds (surface gap over closing
    speed) is below ``DUE_TTC_S``. Adjusted: over the last ``LOOKBACK_S`` their
    along-route speed fell by ``SLOW_FRACTION`` of its top, or they moved across
    the route faster than ``SWERVE_MPS`` (the thresholds of the ETH/UCY
    measurement, ``training.rear_approach``).

    Args:
        histories_W: ``(H, K, 2)`` [m] positions at ``dt_s``, oldest first, the last one now.
        dt_s: spacing of the histories [s].
        robot_xy_W: ``(2,)`` [m].
        robot_velocity_W: ``(2,)`` [m/s].
        tangent: ``(2,)`` unit along-route direction.
        robot_radius_m: [m].
    """
    hist = np.asarray(histories_W, dtype=float)
    if hist.shape[0] == 0 or hist.shape[1] < 2:
        return np.zeros(hist.shape[0], dtype=bool)
    normal = np.array([-tangent[1], tangent[0]])
    k = min(hist.shape[1] - 1, max(1, int(round(LOOKBACK_S / dt_s))))
    recent = hist[:, -(k + 1):]
    vel = np.diff(recent, axis=1) / dt_s  # (H, k, 2)
    along = vel @ tangent
    across = vel @ normal
    now_along = along[:, -1]
    slowed = now_along < (1.0 - SLOW_FRACTION) * np.max(along, axis=1)
    swerved = np.max(np.abs(across), axis=1) > SWERVE_MPS
    rel = hist[:, -1] - robot_xy_W
    gap = np.hypot(rel[:, 0], rel[:, 1]) - robot_radius_m - HUMAN_RADIUS_M
    closing = now_along - float(robot_velocity_W @ tangent)
    due = (closing > 0.0) & (np.maximum(gap, 0.0) < DUE_TTC_S * np.maximum(closing, 0.0))
    return np.asarray(due & ~slowed & ~swerved)


def apply_rear_yield(
    samples_W: np.ndarray,
    positions_W: np.ndarray,
    velocities_W: np.ndarray,
    robot_xy_W: np.ndarray,
    robot_velocity_W: np.ndarray,
    tangent: np.ndarray,
    robot_radius_m: float,
    dt_s: float,
    robot_brake_mps2: float = 0.0,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """Samples ``(H, S, T, 2)`` [m] with the closing rear humans' futures yielding to the robot.

    Args:
        samples_W: ``(H, S, T, 2)`` [m] predicted samples, step t at ``(t + 1) * dt_s``.
        positions_W: ``(H, 2)`` [m] the humans now.
        velocities_W: ``(H, 2)`` [m/s] their tracked velocities.
        robot_xy_W: ``(2,)`` [m] the robot now.
        robot_velocity_W: ``(2,)`` [m/s] its velocity.
        robot_brake_mps2: the robot's path the humans keep their gap to brakes at
            this rate from ``robot_velocity_W`` to a stop (0: constant velocity).
            The planner passes its braking limit: whatever its candidates do,
            a yielding human keeps their clearance (the prediction does not
            depend on the candidate).
        skip: ``(H,)`` humans left as predicted (e.g. ``not_yielding``); None: none.
        tangent: ``(2,)`` unit along-route direction.
        robot_radius_m: [m].
        dt_s: step of the samples [s].

    Returns:
        A new array when any human is changed; ``samples_W`` itself otherwise.
    """
    if samples_W.shape[0] == 0:
        return samples_W
    _, s, t, _ = samples_W.shape
    v_robot_now = float(robot_velocity_W @ tangent)
    times = dt_s * np.arange(0, t + 1)  # (T + 1,): now, then each sample step
    if robot_brake_mps2 > 0.0 and v_robot_now > 0.0:
        moving = np.minimum(times, v_robot_now / robot_brake_mps2)
        path = float(robot_xy_W @ tangent) + v_robot_now * moving - 0.5 * robot_brake_mps2 * moving**2
        speeds = np.maximum(v_robot_now - robot_brake_mps2 * times, 0.0)
    else:
        path = float(robot_xy_W @ tangent) + v_robot_now * times
        speeds = np.full(t + 1, v_robot_now)
    # Closing in on the robot's path: faster than the robot at the end of the horizon.
    closing = closing_rear(positions_W, velocities_W, robot_xy_W, speeds[-1] * tangent, tangent, robot_radius_m)
    if skip is not None:
        closing &= ~np.asarray(skip, dtype=bool)
    rows = np.flatnonzero(closing)
    if len(rows) == 0:
        return samples_W
    out = np.array(samples_W, dtype=float, copy=True)
    normal = np.array([-tangent[1], tangent[0]])
    robot_lateral_now = float(robot_xy_W @ normal)
    robot_along = path[1:]  # (T,)
    corridor = robot_radius_m + HUMAN_RADIUS_M + CORRIDOR_MARGIN_M
    swerving = np.arange(s) < int(round(SWERVE_SHARE * s))  # (S,)
    for h in rows:
        start = np.asarray(positions_W[h], dtype=float)
        along = out[h] @ tangent  # (S, T)
        lateral = out[h] @ normal - robot_lateral_now
        lateral_now = float(start @ normal) - robot_lateral_now
        side = 1.0 if lateral_now >= 0.0 else -1.0
        # Swerve: ramp the sideways offset in from the step the sample's time to contact is ONSET_TTC_S.
        steps_along = np.diff(np.concatenate([np.full((s, 1), float(start @ tangent)), along], axis=1), axis=1)
        closing = steps_along / dt_s - speeds[None, 1:]
        gap = robot_along[None, :] - along
        onset = (gap - KEEP_GAP_M) <= np.maximum(closing, 0.0) * ONSET_TTC_S
        started = np.cumsum(onset, axis=1) > 0
        since_s = np.cumsum(started, axis=1) * dt_s
        ramp = np.clip(since_s / ONSET_TTC_S, 0.0, 1.0)
        extra = max(SWERVE_OFFSET_M - abs(lateral_now), 0.0)
        lateral = np.where(swerving[:, None], lateral + side * extra * ramp, lateral)
        # Slow: inside the corridor, the along-route speed keeps the gap behind the robot's path.
        new_along = np.empty_like(along)
        prev = np.full(s, float(start @ tangent))
        for k in range(t):
            step_v = steps_along[:, k] / dt_s
            gap_k = path[k] - prev
            cap = np.maximum(speeds[k] + (gap_k - KEEP_GAP_M) / ONSET_TTC_S, 0.0)
            inside = np.abs(lateral[:, k]) < corridor
            v = np.where(inside, np.minimum(step_v, cap), step_v)
            prev = prev + v * dt_s
            new_along[:, k] = prev
        out[h] = (
            new_along[..., None] * tangent[None, None, :]
            + (lateral + robot_lateral_now)[..., None] * normal[None, None, :]
        )
    return out
