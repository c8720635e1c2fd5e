"""The terms of HATEB's timed elastic band, as one nonlinear least-squares problem.

Rösmann et al. 2012/2017 (timed elastic band) and Singamaneni et al. 2021
(CoHAN's human-aware terms). Each term is a weighted residual whose square is
its cost; hinge terms are zero inside their admissible interval, as TEB's
``penaltyBoundToInterval``. The residual vector stacks, per band segment
``k`` (poses ``k, k+1`` and interval ``dT_k``):

- ``kinematics``: non-holonomic constraint
  ``(cos th_k + cos th_{k+1}) dy_k - (sin th_k + sin th_{k+1}) dx_k``;
- ``forward``: driving backwards, ``max(0, -(dx_k cos th_k + dy_k sin th_k))``;
- ``speed``, ``turn``: ``max(0, |v_k| - v_max)``, ``max(0, |w_k| - w_max)``;
- ``accel``: ``max(0, |v_k - v_{k-1}| / ((dT_{k-1} + dT_k)/2) - a_max)``;
- ``time``: ``dT_k`` (time optimality);

per pose ``k >= 1``: ``walls`` (clearance below a margin); per pose and human
``i``: ``safety`` (distance to the human's predicted position at the pose's
time below the safety distance), ``ttc`` (time to collision below a threshold,
with the segment's velocity) and ``direction`` (driving at a human who walks
toward the robot); and ``goal`` (the last pose's offset from the local goal).

Every residual is computed for a batch of variable vectors at once, so the
forward-difference Jacobian costs one vectorised evaluation instead of one per
variable (g2o gets the same effect from per-edge analytic Jacobians). On the
fast path (``planner.fast.base.compiled()``) the stacked residuals come from the
compiled loop of ``planner.fast.baselines.band_terms``, to the bit the numpy reference's
``_blocks``, which ``term_costs`` and the numpy path keep using.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.baselines.common import UnicycleLimits, WallField, wrap_angle
from planner.fast import base as kernels
from planner.fast.baselines import band_terms as band_kernels
from planner.state import HumanTrack, RobotState

TERMS = ("kinematics", "forward", "speed", "turn", "accel", "time", "walls", "safety", "ttc", "direction", "goal")


@dataclass(frozen=True)
class BandWeights:
    """Residual weights (a term's cost is its weight squared times its residual squared).

    Attributes:
        kinematics: non-holonomic constraint.
        forward: forward driving.
        speed: speed limit [per m/s over].
        turn: turn-rate limit [per rad/s over].
        accel: acceleration limit [per m/s^2 over].
        time: time optimality [per s].
        walls: wall clearance [per m short].
        wall_margin_m: clearance wanted beyond the robot's radius [m].
        safety: human safety distance [per m short].
        safety_margin_m: distance wanted between bodies [m].
        ttc: time to collision [per unit of (1 - ttc / threshold)].
        ttc_threshold_s: time to collision below which the term acts [s].
        direction: directional cost [per (m/s) / m].
        goal: local goal [per m].
    """

    kinematics: float = 30.0
    forward: float = 10.0
    speed: float = 10.0
    turn: float = 3.0
    accel: float = 1.5
    time: float = 1.0
    walls: float = 30.0
    wall_margin_m: float = 0.15
    safety: float = 20.0
    safety_margin_m: float = 0.5
    ttc: float = 12.0
    ttc_threshold_s: float = 2.0
    direction: float = 1.5
    goal: float = 1.5


class BandProblem:
    """One solve of the band: fixed robot, goal, humans; variables poses 1..N and intervals.

    The variable vector is ``z = [x_1..x_N, y_1..y_N, th_1..th_N, dT_0..dT_{N-1}]``.
    """

    def __init__(
        self,
        robot: RobotState,
        goal_W: np.ndarray,
        humans: tuple[HumanTrack, ...],
        walls: WallField,
        limits: UnicycleLimits,
        robot_radius_m: float,
        pose_times_s: np.ndarray,
        weights: BandWeights,
    ) -> None:
        self.robot = robot
        self.goal_W = np.asarray(goal_W, dtype=float)
        self.walls = walls
        self.limits = limits
        self.robot_radius_m = robot_radius_m
        self.w = weights
        self.n = len(pose_times_s) - 1
        h = len(humans)
        self.h = h
        t = np.asarray(pose_times_s, dtype=float)[1:]  # (N,) times of poses 1..N
        if h:
            pos = np.stack([hm.position_W for hm in humans])  # (H, 2)
            self.human_vel = np.stack([hm.velocity_W for hm in humans])  # (H, 2)
            self.human_at = pos[:, None, :] + self.human_vel[:, None, :] * t[None, :, None]  # (H, N, 2)
            self.contact = robot_radius_m + np.array([hm.radius_m for hm in humans])  # (H,)
        else:
            self.human_vel = np.zeros((0, 2))
            self.human_at = np.zeros((0, self.n, 2))
            self.contact = np.zeros(0)
        self._robot = np.array([robot.x_m, robot.y_m, robot.theta_rad, robot.v_mps], dtype=float)
        given = {**{name: getattr(weights, name) for name in band_kernels.WEIGHT_ORDER[:14]},
                 "v_max_mps": limits.v_max_mps, "omega_max_radps": limits.omega_max_radps,
                 "accel_mps2": limits.accel_mps2}
        self._weights = np.array([float(given[name]) for name in band_kernels.WEIGHT_ORDER])

    # --- packing ------------------------------------------------------------------

    def pack(self, poses: np.ndarray, dts: np.ndarray) -> np.ndarray:
        return np.concatenate([poses[1:, 0], poses[1:, 1], poses[1:, 2], dts])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses ``(..., N+1, 3)`` (pose 0 = the robot) and intervals ``(..., N)`` of ``z (..., 4N)``."""
        n = self.n
        z = np.asarray(z, dtype=float)
        batch = z.shape[:-1]
        poses = np.empty(batch + (n + 1, 3))
        poses[..., 0, :] = (self.robot.x_m, self.robot.y_m, self.robot.theta_rad)
        poses[..., 1:, 0] = z[..., :n]
        poses[..., 1:, 1] = z[..., n : 2 * n]
        poses[..., 1:, 2] = z[..., 2 * n : 3 * n]
        return poses, z[..., 3 * n :].copy()

    def bounds(self, dt_min_s: float, dt_max_s: float) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        lower = np.concatenate([np.full(3 * n, -np.inf), np.full(n, dt_min_s)])
        upper = np.concatenate([np.full(3 * n, np.inf), np.full(n, dt_max_s)])
        return lower, upper

    # --- kinematics -------------------------------------------------------------

    @staticmethod
    def _segments(poses: np.ndarray, dts: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per segment: offsets ``(..., N, 2)``, cos/sin of pose headings ``(..., N+1)``,
        forward progress, signed speed and turn rate ``(..., N)``."""
        d = np.diff(poses[..., :2], axis=-2)
        c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
        along = d[..., 0] * c[..., :-1] + d[..., 1] * s[..., :-1]
        v = along / dts
        omega = wrap_angle(np.diff(poses[..., 2], axis=-1)) / dts
        return d, c, s, along, v, omega

    def first_twist(self, poses: np.ndarray, dts: np.ndarray) -> tuple[float, float]:
        """Speed and turn rate of the band's first segment."""
        _, _, _, _, v, omega = self._segments(poses, dts)
        return float(v[0]), float(omega[0])

    def states(self, poses: np.ndarray, dts: np.ndarray) -> np.ndarray:
        """Band as ``(N+1, 5)`` rows ``(x, y, theta, v, omega)``."""
        _, _, _, _, v, omega = self._segments(poses, dts)
        out = np.zeros((self.n + 1, 5))
        out[:, :3] = poses
        out[:-1, 3], out[:-1, 4] = v, omega
        out[-1, 3], out[-1, 4] = v[-1], omega[-1]
        return out

    # --- residuals --------------------------------------------------------------

    def _blocks(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Weighted residuals of each term, ``(B, m_term)`` for ``z (B, 4N)``."""
        w, lim = self.w, self.limits
        poses, dts = self.unpack(z)
        batch = poses.shape[0]
        d, c, s, along, v, omega = self._segments(poses, dts)
        blocks: dict[str, np.ndarray] = {}
        blocks["kinematics"] = w.kinematics * (
            (c[:, :-1] + c[:, 1:]) * d[..., 1] - (s[:, :-1] + s[:, 1:]) * d[..., 0]
        )
        blocks["forward"] = w.forward * np.maximum(0.0, -along)
        blocks["speed"] = w.speed * np.maximum(0.0, np.abs(v) - lim.v_max_mps)
        blocks["turn"] = w.turn * np.maximum(0.0, np.abs(omega) - lim.omega_max_radps)
        v_prev = np.concatenate([np.full((batch, 1), self.robot.v_mps), v[:, :-1]], axis=1)
        span = np.concatenate([dts[:, :1], 0.5 * (dts[:, :-1] + dts[:, 1:])], axis=1)
        blocks["accel"] = w.accel * np.maximum(0.0, np.abs(v - v_prev) / span - lim.accel_mps2)
        blocks["time"] = w.time * dts
        pts = poses[:, 1:, :2]  # (B, N, 2)
        clearance = self.walls.distance(pts.reshape(-1, 2)).reshape(batch, self.n) - self.robot_radius_m
        blocks["walls"] = w.walls * np.maximum(0.0, w.wall_margin_m - clearance)
        if self.h:
            vel_r = np.stack([v * c[:, :-1], v * s[:, :-1]], axis=-1)  # (B, N, 2) segments 0..N-1
            vel_pose = np.concatenate([vel_r[:, 1:], vel_r[:, -1:]], axis=1)  # leaving poses 1..N
            rel = self.human_at[None] - pts[:, None]  # (B, H, N, 2) robot -> human
            dist = np.linalg.norm(rel, axis=-1)  # (B, H, N)
            safe = self.contact[None, :, None] + w.safety_margin_m
            blocks["safety"] = (w.safety * np.maximum(0.0, safe - dist)).reshape(batch, -1)
            wrel = self.human_vel[None, :, None, :] - vel_pose[:, None]  # (B, H, N, 2)
            a = np.sum(wrel * wrel, axis=-1)
            b = 2.0 * np.sum(rel * wrel, axis=-1)
            cc = dist**2 - (self.contact[None, :, None] + 0.1) ** 2
            disc = b * b - 4.0 * a * cc
            approaching = (b < 0.0) & (disc > 0.0) & (a > 1e-9)
            root = (-b - np.sqrt(np.maximum(disc, 0.0))) / np.maximum(2.0 * a, 1e-9)
            ttc = np.where(cc <= 0.0, 0.0, np.where(approaching, root, np.inf))
            blocks["ttc"] = (w.ttc * np.maximum(0.0, 1.0 - ttc / w.ttc_threshold_s)).reshape(batch, -1)
            unit = rel / np.maximum(dist, 1e-6)[..., None]
            toward_h = np.maximum(0.0, np.sum(vel_pose[:, None] * unit, axis=-1))
            toward_r = np.maximum(0.0, -np.sum(self.human_vel[None, :, None, :] * unit, axis=-1))
            blocks["direction"] = (
                w.direction * np.sqrt(toward_h * toward_r) / np.maximum(dist, 1.0)
            ).reshape(batch, -1)
        else:
            for name in ("safety", "ttc", "direction"):
                blocks[name] = np.zeros((batch, 0))
        blocks["goal"] = w.goal * (poses[:, -1, :2] - self.goal_W)
        return blocks

    def _stacked(self, z: np.ndarray) -> np.ndarray:
        if kernels.numba is not None and kernels.compiled():
            return self._stacked_compiled(z)
        blocks = self._blocks(z)
        return np.concatenate([blocks[name] for name in TERMS], axis=1)

    def _stacked_compiled(self, z: np.ndarray) -> np.ndarray:
        """``_stacked`` by the compiled loop; the wall clearance is the reference's interpolation."""
        z = np.asarray(z, dtype=float)
        n = self.n
        pts = np.stack([z[:, :n], z[:, n : 2 * n]], axis=-1).reshape(-1, 2)
        clearance = self.walls.distance(pts).reshape(z.shape[0], n) - self.robot_radius_m
        return band_kernels.band_residuals(
            z, self._robot, self.goal_W, np.ascontiguousarray(self.human_at), np.ascontiguousarray(self.human_vel),
            np.ascontiguousarray(self.contact, dtype=float), clearance, self._weights,
        )

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """The stacked residual vector ``(M,)`` at ``z (4N,)``."""
        return np.asarray(self._stacked(np.asarray(z)[None])[0])

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Forward-difference Jacobian ``(M, 4N)``, every perturbation evaluated in one batch."""
        z = np.asarray(z, dtype=float)
        step = 1e-6 * np.maximum(1.0, np.abs(z))
        batch = np.vstack([z, z + np.diag(step)])
        r = self._stacked(batch)
        return np.asarray(((r[1:] - r[0]) / step[:, None]).T)

    def term_costs(self, z: np.ndarray) -> dict[str, float]:
        """Each term's cost (sum of its squared residuals) at ``z``."""
        return {name: float(np.sum(r * r)) for name, r in self._blocks(np.asarray(z)[None]).items()}
