"""Constant-velocity prediction with sampled noise (CVM-S).

Schöller, Aravantinos, Lay and Knoll, "What the Constant Velocity Model Can
Teach Us About Pedestrian Motion Prediction" (RA-L 2020) show that a constant
velocity model with sampled heading noise is a strong pedestrian predictor.
Each sample takes the velocity from the last two observed positions, turns it
by a heading offset drawn once per sample (so the spread grows linearly with
time) plus a slow heading random walk, and scales it by a sampled speed
factor. It is the planner's fast default and the fallback of the Social GAN.
"""

from __future__ import annotations

import numpy as np

from planner.fast import base as kernels
from planner.fast.prediction import cv as fast
from planner.prediction.base import Prediction, PredictionRequest


def cv_samples_numpy(
    last: np.ndarray,
    velocity: np.ndarray,
    offset: np.ndarray,
    walk_steps: np.ndarray,
    angle_scale: np.ndarray,
    factor: np.ndarray,
    dt: float,
) -> np.ndarray:
    """``(H, S, T, 2)`` [m] CVM-S sample paths from their drawn noise: ``predict``'s own expression
    (the reference, and the path without numba)."""
    walk = np.cumsum(walk_steps, axis=-1)
    angle = (offset[..., None] + walk) * angle_scale[:, None, None]
    cos, sin = np.cos(angle), np.sin(angle)
    vx, vy = velocity[:, None, None, 0], velocity[:, None, None, 1]
    step = np.stack([cos * vx - sin * vy, sin * vx + cos * vy], axis=-1) * factor[..., None, None] * dt
    return np.asarray(last[:, None, None, :] + np.cumsum(step, axis=2))


def cv_samples(
    last: np.ndarray,
    velocity: np.ndarray,
    offset: np.ndarray,
    walk_steps: np.ndarray,
    angle_scale: np.ndarray,
    factor: np.ndarray,
    dt: float,
) -> np.ndarray:
    """``cv_samples_numpy``'s paths, in one compiled loop (``planner.fast.prediction.cv``) where numba imports.

    Args:
        last: ``(H, 2)`` [m] each human now.
        velocity: ``(H, 2)`` [m/s] each human's velocity.
        offset: ``(H, S)`` [rad] each sample's heading offset.
        walk_steps: ``(H, S, T)`` [rad] each sample's heading walk steps (summed here).
        angle_scale: ``(H,)`` the lateral cap's factor on the heading noise.
        factor: ``(H, S)`` each sample's speed factor.
        dt: step [s].
    """
    if kernels.numba is None:
        return cv_samples_numpy(last, velocity, offset, walk_steps, angle_scale, factor, dt)
    return fast.cv_samples(last, velocity, offset, walk_steps, angle_scale, factor, dt)


class ConstantVelocityPredictor:
    """CVM-S: constant velocity with sampled heading and speed noise.

    Args:
        heading_sigma_rad: std of the per-sample heading offset [rad].
        heading_walk_sigma_radps: std of the heading random walk per sqrt(second).
        speed_sigma: std of the multiplicative speed factor (around 1, clipped at 0).
        lateral_sigma_cap_mps: cap on the sideways velocity spread a heading offset
            gives [m/s]: for a walker faster than ``cap / heading_sigma_rad`` the
            heading noise shrinks so that the sideways spread stays at the cap
            (None: no cap, plain CVM-S).
        speed_sigma_cap_mps: cap on the std of the speed itself [m/s] (None: no cap).
    """

    name = "cv"

    def __init__(
        self,
        heading_sigma_rad: float = 0.15,
        heading_walk_sigma_radps: float = 0.1,
        speed_sigma: float = 0.15,
        lateral_sigma_cap_mps: float | None = None,
        speed_sigma_cap_mps: float | None = None,
    ) -> None:
        for label, value in (
            ("heading_sigma_rad", heading_sigma_rad),
            ("heading_walk_sigma_radps", heading_walk_sigma_radps),
            ("speed_sigma", speed_sigma),
            ("lateral_sigma_cap_mps", lateral_sigma_cap_mps),
            ("speed_sigma_cap_mps", speed_sigma_cap_mps),
        ):
            if value is not None and not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{label} must be finite and >= 0, got {value}")
        self.heading_sigma_rad = heading_sigma_rad
        self.heading_walk_sigma_radps = heading_walk_sigma_radps
        self.speed_sigma = speed_sigma
        self.lateral_sigma_cap_mps = lateral_sigma_cap_mps
        self.speed_sigma_cap_mps = speed_sigma_cap_mps

    def predict(self, request: PredictionRequest) -> Prediction:
        """Sample ``(H, S, T, 2)`` futures; step t is at ``(t + 1) * dt_s`` after now.

        Raises: ValueError on malformed histories.
        """
        hist = np.asarray(request.histories_W, dtype=float)
        if hist.ndim != 3 or hist.shape[-1] != 2 or hist.shape[1] < 1:
            raise ValueError(f"histories_W must be (H, K>=1, 2), got {hist.shape}")
        h, s, t = hist.shape[0], request.samples, request.horizon_steps
        dt = request.dt_s
        if h == 0:
            return Prediction(np.zeros((0, s, t, 2)), dt, self.name)
        last = hist[:, -1]
        if hist.shape[1] >= 2:
            velocity = (hist[:, -1] - hist[:, -2]) / dt
        else:
            velocity = np.zeros((h, 2))
        offset, walk, angle_scale, factor = self._draws(velocity, s, t, dt, request.seed)
        angle = (offset + walk) * angle_scale
        cos, sin = np.cos(angle), np.sin(angle)
        vx, vy = velocity[:, None, None, 0], velocity[:, None, None, 1]
        step = np.stack([cos * vx - sin * vy, sin * vx + cos * vy], axis=-1) * factor[..., None] * dt
        samples = last[:, None, None, :] + np.cumsum(step, axis=2)
        return Prediction(samples_W=samples, dt_s=dt, predictor=self.name)

    def _draws(
        self, velocity: np.ndarray, s: int, t: int, dt: float, seed: int | None, cumulate: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The sampled noise of ``predict``, in its draw order.

        Returns:
            ``(offset (H, S, 1), walk (H, S, T), angle_scale (H, 1, 1), factor (H, S, 1))``: the
            heading offset, the cumulated heading walk [rad] (its steps when not ``cumulate``),
            the cap's factor on both and the speed factor (>= 0).
        """
        h = velocity.shape[0]
        rng = np.random.default_rng(seed)
        offset = rng.normal(0.0, self.heading_sigma_rad, size=(h, s, 1))
        walk = rng.normal(0.0, self.heading_walk_sigma_radps * np.sqrt(dt), size=(h, s, t))
        if cumulate:
            walk = np.cumsum(walk, axis=-1)
        speed = np.hypot(velocity[:, 0], velocity[:, 1])
        angle_scale = self._noise_scale(speed, self.heading_sigma_rad, self.lateral_sigma_cap_mps)
        speed_scale = self._noise_scale(speed, self.speed_sigma, self.speed_sigma_cap_mps)
        factor = np.clip(1.0 + rng.normal(0.0, self.speed_sigma, size=(h, s, 1)) * speed_scale, 0.0, None)
        return offset, walk, angle_scale, factor

    def predict_compiled(
        self, last_W: np.ndarray, previous_W: np.ndarray, dt_s: float, samples: int, horizon_steps: int, seed: int | None
    ) -> np.ndarray:
        """``predict``'s samples ``(H, S, T, 2)`` [m] from the last two history rows, in one compiled loop.

        The same draws and the same float64 operations in the same order as ``predict``
        (``planner.fast.prediction.cv``), without its ``(H, S, T)`` temporaries; numpy when
        numba is not importable. The ``distilled`` planner's guard predicts with this.

        Args:
            last_W: ``(H, 2)`` [m] each human now (the history's last row).
            previous_W: ``(H, 2)`` [m] one ``dt_s`` before (its row before; ``last_W`` for none).
            dt_s: step [s].
            samples: S.
            horizon_steps: T.
            seed: the request's seed.
        """
        last = np.asarray(last_W, dtype=float).reshape(-1, 2)
        h = last.shape[0]
        if h == 0:
            return np.zeros((0, samples, horizon_steps, 2))
        velocity = (last - np.asarray(previous_W, dtype=float).reshape(-1, 2)) / dt_s
        offset, walk_steps, angle_scale, factor = self._draws(velocity, samples, horizon_steps, dt_s, seed, cumulate=False)
        return cv_samples(last, velocity, offset[..., 0], walk_steps, angle_scale[:, 0, 0], factor[..., 0], dt_s)

    @staticmethod
    def _noise_scale(speed: np.ndarray, sigma: float, cap_mps: float | None) -> np.ndarray:
        """``(H, 1, 1)`` factor on a relative noise of std ``sigma`` so that ``sigma * speed``
        stays within ``cap_mps`` (1 where there is no cap or the walker is slow)."""
        if cap_mps is None or sigma <= 0.0:
            return np.ones((speed.size, 1, 1))
        return np.minimum(1.0, cap_mps / np.maximum(sigma * speed, 1e-9))[:, None, None]
