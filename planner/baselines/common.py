"""Shared helpers for the baseline planners: walls, goals, unicycle tracking, labels.

The three baselines (CADRL, PSMM, HATEB) come from papers that each assume a
slightly different robot and world. These helpers give them the same footing
in peekpass: a distance field of the known static map (Euclidean distance
transform, scipy.ndimage), a receding local goal on the way to the mission
goal, conversion of a desired planar velocity into a unicycle twist under
speed, turn-rate and acceleration limits, a short rollout of a twist for
display, and the maneuver read-off shared with the dashboard (CRUISE / FOLLOW /
PASS; a label describes the chosen motion, it never decides it).

The distance transform follows the exact EDT of Maurer et al. 2003 as
implemented by ``scipy.ndimage.distance_transform_edt``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from planner.state import (
    Command,
    GridSpec,
    HumanTrack,
    Maneuver,
    Observation,
    PlanResult,
    RobotState,
)


@dataclass(frozen=True)
class UnicycleLimits:
    """Kinematic limits the baselines respect when turning a plan into a twist.

    Attributes:
        v_max_mps: top forward speed [m/s] (the profile's v_max when built from an observation).
        omega_max_radps: top turn rate [rad/s].
        accel_mps2: top forward acceleration / deceleration [m/s^2].
        dt_s: control period [s].
    """

    v_max_mps: float = 3.0
    omega_max_radps: float = 2.0
    accel_mps2: float = 2.0
    dt_s: float = 0.1

    def __post_init__(self) -> None:
        if not (self.v_max_mps > 0 and self.omega_max_radps > 0 and self.accel_mps2 > 0):
            raise ValueError("unicycle limits must be positive")
        if not self.dt_s > 0:
            raise ValueError("dt_s must be positive")


class WallField:
    """Distance to the nearest static obstacle, from the known global map.

    Built once per distinct map (the static map does not change during an
    episode) and queried with bilinear interpolation. Points off the grid are
    treated as inside an obstacle (distance 0).
    """

    def __init__(self, grid: GridSpec, occupied: np.ndarray) -> None:
        self.grid = grid
        occ = np.asarray(occupied, dtype=bool)
        if occ.shape != (grid.rows, grid.cols):
            raise ValueError(f"occupancy shape {occ.shape} != grid {(grid.rows, grid.cols)}")
        if occ.any():
            dist_cells = ndimage.distance_transform_edt(~occ)
        else:
            dist_cells = np.full(occ.shape, 1e3)
        #: ``(rows, cols)`` [m] distance from each free cell centre to the nearest occupied cell centre.
        self.distance_m = np.asarray(dist_cells, dtype=float) * grid.resolution_m
        gy, gx = np.gradient(self.distance_m, grid.resolution_m)
        self._grad_x = gx
        self._grad_y = gy

    def _coords(self, xy_W: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy_W, dtype=float).reshape(-1, 2)
        res = self.grid.resolution_m
        col = (xy[:, 0] - self.grid.origin_x_m) / res - 0.5
        row = (xy[:, 1] - self.grid.origin_y_m) / res - 0.5
        return np.vstack([row, col])

    def distance(self, xy_W: np.ndarray) -> np.ndarray:
        """Clearance ``(N,)`` [m] of points ``(N, 2)`` [m] from the nearest obstacle."""
        coords = self._coords(xy_W)
        out = ndimage.map_coordinates(self.distance_m, coords, order=1, mode="constant", cval=0.0)
        return np.asarray(out)

    def gradient(self, xy_W: np.ndarray) -> np.ndarray:
        """Unit-ish direction ``(N, 2)`` of increasing clearance (away from the nearest wall)."""
        coords = self._coords(xy_W)
        gx = ndimage.map_coordinates(self._grad_x, coords, order=1, mode="nearest")
        gy = ndimage.map_coordinates(self._grad_y, coords, order=1, mode="nearest")
        g = np.stack([gx, gy], axis=-1)
        norm = np.linalg.norm(g, axis=-1, keepdims=True)
        return np.asarray(g / np.maximum(norm, 1e-9))


class WallFieldCache:
    """Keeps the last ``WallField`` and rebuilds it only when the map changes."""

    def __init__(self) -> None:
        self._key: tuple[GridSpec, int] | None = None
        self._field: WallField | None = None

    def get(self, obs: Observation) -> WallField:
        occ = np.ascontiguousarray(obs.static_occupied, dtype=bool)
        key = (obs.grid, hash(occ.tobytes()))
        if self._field is None or key != self._key:
            self._field = WallField(obs.grid, occ)
            self._key = key
        return self._field


def local_goal(obs: Observation, lookahead_m: float) -> np.ndarray:
    """Point ``(2,)`` [m] on the segment from the robot to the mission goal, at most ``lookahead_m`` away."""
    assert obs.goal_W is not None
    robot = obs.robot.position_W
    delta = np.asarray(obs.goal_W, dtype=float) - robot
    dist = float(np.linalg.norm(delta))
    if dist <= lookahead_m or dist < 1e-9:
        return np.asarray(obs.goal_W, dtype=float)
    return np.asarray(robot + delta * (lookahead_m / dist))


class RouteLine:
    """The straight route from where a mission started to its goal, and a carrot on it.

    The baselines' papers follow a global plan; in a straight hallway the plan
    is the line from the robot's position when the goal was set to the goal
    (which keeps the robot in the lane it started in, its right-hand lane).
    The carrot is the point ``lookahead_m`` beyond the robot's projection on
    that line, clipped to the goal.
    """

    def __init__(self) -> None:
        self._origin_W: np.ndarray | None = None
        self._goal_W: np.ndarray | None = None

    def reset(self) -> None:
        self._origin_W = None
        self._goal_W = None

    def carrot(self, obs: Observation, lookahead_m: float) -> np.ndarray:
        """Point ``(2,)`` [m] on the route ``lookahead_m`` ahead of the robot's projection."""
        assert obs.goal_W is not None
        goal = np.asarray(obs.goal_W, dtype=float)
        robot = obs.robot.position_W
        if self._goal_W is None or self._origin_W is None or float(np.linalg.norm(goal - self._goal_W)) > 0.5:
            self._origin_W, self._goal_W = robot.copy(), goal.copy()
        origin = self._origin_W
        route = goal - origin
        length = float(np.linalg.norm(route))
        if length < 1e-6:
            return goal
        along = float((robot - origin) @ route) / length
        if along + lookahead_m >= length:
            return goal
        return np.asarray(origin + route * (max(along, 0.0) + lookahead_m) / length)


def wrap_angle(angle: float | np.ndarray) -> np.ndarray:
    """Wrap angles to ``(-pi, pi]``."""
    return np.asarray(np.arctan2(np.sin(angle), np.cos(angle)))


def limit_twist(robot: RobotState, v_mps: float, omega_radps: float, limits: UnicycleLimits) -> Command:
    """Clip a twist to the speed, turn-rate and one-period acceleration limits."""
    dv = limits.accel_mps2 * limits.dt_s
    v = float(np.clip(v_mps, robot.v_mps - dv, robot.v_mps + dv))
    v = float(np.clip(v, 0.0, limits.v_max_mps))
    omega = float(np.clip(omega_radps, -limits.omega_max_radps, limits.omega_max_radps))
    return Command(v, omega)


def track_velocity(
    robot: RobotState,
    velocity_W: np.ndarray,
    limits: UnicycleLimits,
    heading_gain: float = 2.5,
) -> Command:
    """Turn a desired planar velocity ``(2,)`` [m/s] into a unicycle twist.

    The turn rate steers the heading toward the desired direction; the forward
    speed is the desired speed scaled by the cosine of the heading error (zero
    when the desired direction is behind the robot), so the robot slows while
    it turns instead of swinging wide.
    """
    vel = np.asarray(velocity_W, dtype=float)
    speed = float(np.linalg.norm(vel))
    if speed < 1e-6:
        return limit_twist(robot, 0.0, 0.0, limits)
    heading = math.atan2(vel[1], vel[0])
    err = float(wrap_angle(heading - robot.theta_rad))
    omega = heading_gain * err
    v = speed * max(math.cos(err), 0.0)
    return limit_twist(robot, v, omega, limits)


def rollout_twist(robot: RobotState, command: Command, dt_s: float, steps: int) -> np.ndarray:
    """States ``(steps+1, 5)`` rows ``(x, y, theta, v, omega)`` holding ``command`` constant."""
    out = np.zeros((steps + 1, 5))
    x, y, th = robot.x_m, robot.y_m, robot.theta_rad
    out[0] = (x, y, th, robot.v_mps, robot.omega_radps)
    for k in range(1, steps + 1):
        x += command.v_mps * math.cos(th) * dt_s
        y += command.v_mps * math.sin(th) * dt_s
        th += command.omega_radps * dt_s
        out[k] = (x, y, th, command.v_mps, command.omega_radps)
    return out


def time_to_collision(
    position_W: np.ndarray,
    velocity_W: np.ndarray,
    tracks: tuple[HumanTrack, ...],
    contact_m: float,
) -> float:
    """Smallest time [s] until a disc at ``position_W`` moving at ``velocity_W`` touches a
    human moving at constant velocity (``inf`` when on no collision course).

    ``contact_m`` is the robot radius plus any padding; each track adds its own radius.
    """
    best = math.inf
    for track in tracks:
        rel = track.position_W - position_W
        w = track.velocity_W - velocity_W
        reach = contact_m + track.radius_m
        c = float(rel @ rel) - reach * reach
        if c <= 0.0:
            return 0.0
        a = float(w @ w)
        b = 2.0 * float(rel @ w)
        disc = b * b - 4.0 * a * c
        if a > 1e-12 and b < 0.0 and disc > 0.0:
            best = min(best, (-b - math.sqrt(disc)) / (2.0 * a))
    return best


def nearest_tracks(obs: Observation, count: int) -> tuple[HumanTrack, ...]:
    """The ``count`` seen humans nearest to the robot, nearest first."""
    robot = obs.robot.position_W
    ordered = sorted(obs.tracks, key=lambda t: float(np.linalg.norm(t.position_W - robot)))
    return tuple(ordered[:count])


def label_maneuver(
    obs: Observation,
    states: np.ndarray | None,
    horizon_s: float = 0.0,
    lane_halfwidth_m: float = 0.6,
    ahead_m: float = 4.0,
) -> Maneuver:
    """Read a label off the chosen motion and the scene (the label never decides anything).

    A *blocking* human is one ahead of the robot along its direction to the goal,
    within ``ahead_m`` and within ``lane_halfwidth_m`` of the robot's line
    (offset measured perpendicular to that direction). With none, the robot
    CRUISEs. With one, it PASSes if the planned motion ends level with or ahead
    of that human and laterally clear of them, else it FOLLOWs.

    Args:
        obs: the observation planned on.
        states: ``(T+1, 5)`` planned states, or None (then only the current state counts).
        horizon_s: time the planned states span [s] (where the blocking human is then).
        lane_halfwidth_m: half-width of the robot's lane used for "blocking" [m].
        ahead_m: how far ahead a human counts as blocking [m].
    """
    if obs.goal_W is None:
        return Maneuver.STOP
    robot = obs.robot.position_W
    to_goal = np.asarray(obs.goal_W, dtype=float) - robot
    norm = float(np.linalg.norm(to_goal))
    if norm < 1e-6:
        return Maneuver.CRUISE
    forward = to_goal / norm
    left = np.array([-forward[1], forward[0]])
    blocking: HumanTrack | None = None
    best_ahead = math.inf
    for track in obs.tracks:
        rel = track.position_W - robot
        along = float(rel @ forward)
        across = float(rel @ left)
        same_way = float(track.velocity_W @ forward) > 0.0
        if 0.0 < along < ahead_m and abs(across) < lane_halfwidth_m + track.radius_m and same_way:
            if along < best_ahead:
                best_ahead, blocking = along, track
    if blocking is None:
        return Maneuver.CRUISE
    end = robot if states is None or len(states) == 0 else np.asarray(states[-1, :2])
    human_end = blocking.position_W + blocking.velocity_W * horizon_s
    rel_end = end - human_end
    lateral = abs(float(rel_end @ left))
    moved_out = lateral > lane_halfwidth_m + blocking.radius_m - 0.2
    faster = obs.robot.v_mps > float(blocking.velocity_W @ forward) + 0.1
    if moved_out and faster:
        return Maneuver.PASS
    return Maneuver.FOLLOW


def timed_plan(
    name: str, plan: Callable[[Observation], PlanResult], obs: Observation
) -> PlanResult:
    """Run ``plan(obs)`` so it never raises into the control loop, and time it.

    Returns:
        the plan with ``compute_ms`` filled in, or a stop that names the failure.
    """
    start = time.perf_counter()
    try:
        result = plan(obs)
    except Exception as exc:  # the control loop must never see an exception
        return PlanResult.stopped(f"{name} failed: {type(exc).__name__}: {exc}")
    return replace(result, compute_ms=(time.perf_counter() - start) * 1e3)

