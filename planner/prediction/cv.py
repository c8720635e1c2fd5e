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

from planner.prediction.base import Prediction, PredictionRequest


class ConstantVelocityPredictor:
    """CVM-S: constant velocity with sampled heading and speed noise.

    Args:
        heading_sigma_rad: std of the per-sample heading offset [rad].
        heading_walk_sigma_radps: std of the heading random walk per sqrt(second).
        speed_sigma: std of the multiplicative speed factor (around 1, clipped at 0).
    """

    name = "cv"

    def __init__(
        self,
        heading_sigma_rad: float = 0.15,
        heading_walk_sigma_radps: float = 0.1,
        speed_sigma: float = 0.15,
    ) -> None:
        for label, value in (
            ("heading_sigma_rad", heading_sigma_rad),
            ("heading_walk_sigma_radps", heading_walk_sigma_radps),
            ("speed_sigma", speed_sigma),
        ):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{label} must be finite and >= 0, got {value}")
        self.heading_sigma_rad = heading_sigma_rad
        self.heading_walk_sigma_radps = heading_walk_sigma_radps
        self.speed_sigma = speed_sigma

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
        rng = np.random.default_rng(request.seed)
        offset = rng.normal(0.0, self.heading_sigma_rad, size=(h, s, 1))
        walk = np.cumsum(
            rng.normal(0.0, self.heading_walk_sigma_radps * np.sqrt(dt), size=(h, s, t)), axis=-1
        )
        angle = offset + walk
        factor = np.clip(1.0 + rng.normal(0.0, self.speed_sigma, size=(h, s, 1)), 0.0, None)
        cos, sin = np.cos(angle), np.sin(angle)
        vx, vy = velocity[:, None, None, 0], velocity[:, None, None, 1]
        step = np.stack([cos * vx - sin * vy, sin * vx + cos * vy], axis=-1) * factor[..., None] * dt
        samples = last[:, None, None, :] + np.cumsum(step, axis=2)
        return Prediction(samples_W=samples, dt_s=dt, predictor=self.name)
