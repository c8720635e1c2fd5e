"""CADRL's joint state, action set and one-step lookahead (numpy, shared by planner and trainer).

Chen, Y. F., Liu, M., Everett, M. and How, J. P. (2017), "Decentralized
non-communicating multiagent collision avoidance with deep reinforcement
learning", IEEE ICRA.

The value network sees one robot-human pair at a time in the robot-centred
frame of the paper: the x axis points from the robot to its goal. Per pair
the joint state is (``FEATURES``)::

    d_g, v_pref, v_x, v_y, r, cos th, sin th,     robot: goal distance, preferred speed,
                                                  velocity, radius, heading
    p_x, p_y, u_x, u_y, r_h, r + r_h, d_a         human: position, velocity, radius,
                                                  radius sum, centre distance

With several humans the value of the joint state is the minimum over the
pairs (the paper's multiagent extension). An action is a speed and a heading
change; the lookahead propagates the robot along the chosen velocity and the
humans at constant velocity for ``lookahead_s`` and scores the step with the
paper's reward: ``-0.25`` on collision, ``-0.1 + d_min/2`` when closer than
0.2 m, ``+1`` on reaching the goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FEATURES = (
    "d_goal",
    "v_pref",
    "v_x",
    "v_y",
    "radius",
    "cos_heading",
    "sin_heading",
    "human_x",
    "human_y",
    "human_vx",
    "human_vy",
    "human_radius",
    "radius_sum",
    "distance",
)
N_FEATURES = len(FEATURES)
#: Indices of the features that are speeds (v_pref and both velocities).
SPEED_FEATURES = [1, 2, 3, 9, 10]

#: Where an absent human is put in the robot frame (far behind, standing) [m].
NO_HUMAN_OFFSET_M = (-8.0, 0.0)

COLLISION_REWARD = -0.25
GOAL_REWARD = 1.0
DISCOMFORT_DIST_M = 0.2


@dataclass(frozen=True)
class ActionSet:
    """Speeds (fractions of v_pref) x heading changes.

    The speeds are the paper's exponentially spaced ones (0.13, 0.29, 0.48,
    0.7, 1) plus stop and the midpoints between them: with a 3 m/s v_pref the
    paper's set jumps from 0.87 to 1.44 m/s, and a robot following a 1 m/s
    walker at the faster step closes on them.

    Attributes:
        speed_fracs: ``(S,)`` speeds as fractions of v_pref.
        heading_changes_rad: ``(K,)`` heading changes relative to the current heading [rad].
    """

    speed_fracs: tuple[float, ...] = (0.0, 0.13, 0.22, 0.29, 0.38, 0.48, 0.58, 0.7, 0.85, 1.0)
    heading_changes_rad: tuple[float, ...] = (-0.8, -0.5, -0.25, 0.0, 0.25, 0.5, 0.8)

    def grid(self, v_pref: float, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """All actions: speeds ``(A,)`` [m/s] and absolute headings ``(A,)`` [rad]."""
        s, k = np.meshgrid(np.asarray(self.speed_fracs), np.asarray(self.heading_changes_rad), indexing="ij")
        return (s.ravel() * v_pref, theta + k.ravel())


def pair_features(
    robot_xy: np.ndarray,
    robot_vel: np.ndarray,
    robot_theta: np.ndarray,
    goal_xy: np.ndarray,
    v_pref: float,
    radius: float,
    human_xy: np.ndarray,
    human_vel: np.ndarray,
    human_r: np.ndarray,
) -> np.ndarray:
    """Joint states ``(A, H, N_FEATURES)`` of ``A`` robot states against ``H`` humans.

    Args:
        robot_xy: ``(A, 2)`` [m] robot positions (world frame).
        robot_vel: ``(A, 2)`` [m/s] robot velocities.
        robot_theta: ``(A,)`` [rad] robot headings.
        goal_xy: ``(2,)`` [m] goal.
        v_pref: preferred speed [m/s].
        radius: robot radius [m].
        human_xy: ``(H, 2)`` or ``(A, H, 2)`` [m] human positions.
        human_vel: ``(H, 2)`` [m/s] human velocities.
        human_r: ``(H,)`` [m] human radii.
    """
    a = robot_xy.shape[0]
    to_goal = goal_xy[None, :] - robot_xy  # (A, 2)
    d_g = np.linalg.norm(to_goal, axis=1)
    phi = np.arctan2(to_goal[:, 1], to_goal[:, 0])
    c, s = np.cos(phi), np.sin(phi)

    def rotate(vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cc = c.reshape((a,) + (1,) * (vec.ndim - 2))
        ss = s.reshape((a,) + (1,) * (vec.ndim - 2))
        return vec[..., 0] * cc + vec[..., 1] * ss, -vec[..., 0] * ss + vec[..., 1] * cc

    hxy = np.broadcast_to(human_xy, (a,) + human_xy.shape[-2:])
    h = hxy.shape[1]
    rel = hxy - robot_xy[:, None, :]
    px, py = rotate(rel)
    ux, uy = rotate(np.broadcast_to(human_vel, (a, h, 2)))
    vx, vy = rotate(robot_vel[:, None, :])
    rel_heading = robot_theta - phi
    out = np.empty((a, h, N_FEATURES))
    out[..., 0] = d_g[:, None]
    out[..., 1] = v_pref
    out[..., 2] = vx
    out[..., 3] = vy
    out[..., 4] = radius
    out[..., 5] = np.cos(rel_heading)[:, None]
    out[..., 6] = np.sin(rel_heading)[:, None]
    out[..., 7] = px
    out[..., 8] = py
    out[..., 9] = ux
    out[..., 10] = uy
    out[..., 11] = human_r[None, :]
    out[..., 12] = radius + human_r[None, :]
    out[..., 13] = np.hypot(px, py)
    return out


def pad_humans(
    robot_xy: np.ndarray, human_xy: np.ndarray, human_vel: np.ndarray, human_r: np.ndarray, goal_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """With no humans, one standing far behind the robot (so every state has a pair)."""
    if len(human_xy):
        return human_xy, human_vel, human_r
    to_goal = goal_xy - robot_xy
    norm = float(np.linalg.norm(to_goal))
    fwd = to_goal / norm if norm > 1e-9 else np.array([1.0, 0.0])
    left = np.array([-fwd[1], fwd[0]])
    ghost = robot_xy + NO_HUMAN_OFFSET_M[0] * fwd + NO_HUMAN_OFFSET_M[1] * left
    return ghost[None, :], np.zeros((1, 2)), np.array([0.25])


def closest_approach(
    start_xy: np.ndarray, robot_vel: np.ndarray, human_xy: np.ndarray, human_vel: np.ndarray, duration_s: float
) -> np.ndarray:
    """Smallest centre distance ``(A, H)`` over ``[0, duration_s]`` under constant velocities.

    Args:
        start_xy: ``(2,)`` robot start [m].
        robot_vel: ``(A, 2)`` candidate robot velocities [m/s].
        human_xy: ``(H, 2)`` [m]; human_vel: ``(H, 2)`` [m/s].
    """
    rel0 = human_xy[None, :, :] - start_xy[None, None, :]  # (1, H, 2)
    w = human_vel[None, :, :] - robot_vel[:, None, :]  # (A, H, 2)
    ww = np.sum(w * w, axis=-1)
    t = np.where(ww > 1e-12, -np.sum(rel0 * w, axis=-1) / np.maximum(ww, 1e-12), 0.0)
    t = np.clip(t, 0.0, duration_s)
    closest = rel0 + w * t[..., None]
    return np.asarray(np.linalg.norm(closest, axis=-1))


def step_reward(gap_m: np.ndarray, reached: np.ndarray, hit_wall: np.ndarray) -> np.ndarray:
    """The paper's reward ``(A,)`` from the smallest body gap ``(A,)`` [m] over the step."""
    reward = np.zeros_like(gap_m)
    close = gap_m < DISCOMFORT_DIST_M
    reward = np.where(close, -0.1 + gap_m / 2.0, reward)
    reward = np.where(reached, GOAL_REWARD, reward)
    reward = np.where((gap_m < 0.0) | hit_wall, COLLISION_REWARD, reward)
    return np.asarray(reward)
