"""Resampling between the planner's time grid and a model's own step.

The ETH/UCY-trained predictors (Social GAN, Gupta et al., CVPR 2018; the
residual mixture of :mod:`planner.prediction.resmix`) work at the datasets'
0.4 s step with 8 observed positions; the planner passes histories and wants
samples at its own step (0.1 s). These two functions convert in and out:
linear interpolation, backward extrapolation at the mean velocity for a short
history, and forward continuation of each sample's last segment past the
model's horizon; ``predict_at_model_step`` is both predictors' ``predict``
around them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.prediction.base import (
    Prediction,
    PredictionRequest,
    checked_histories,
    empty_prediction,
)

MODEL_STEP_S = 0.4
"""Time step the ETH/UCY models are trained at (the annotation rate) [s]."""


def resample_histories(histories_W: np.ndarray, dt_s: float, obs_len: int) -> np.ndarray:
    """Resample histories to ``obs_len`` positions at :data:`MODEL_STEP_S`.

    Args:
        histories_W: ``(H, K, 2)`` [m], oldest first, spaced ``dt_s``; K >= 1.
        dt_s: spacing of the rows [s].
        obs_len: number of output positions.

    Returns:
        ``(H, obs_len, 2)`` [m], the last one equal to the newest row. Times
        before the oldest row are extrapolated at the mean velocity of the
        known rows (zero when K == 1).
    """
    h, k, _ = histories_W.shape
    if k < 1:
        raise ValueError("histories need at least one row")
    t_in = (np.arange(k) - (k - 1)) * dt_s  # (K,) <= 0, newest at 0
    t_out = (np.arange(obs_len) - (obs_len - 1)) * MODEL_STEP_S
    out = np.empty((h, obs_len, 2))
    if k == 1:
        out[:] = histories_W[:, :1, :]
        return out
    for axis in range(2):
        vals = histories_W[:, :, axis]  # (H, K)
        idx = np.clip(np.searchsorted(t_in, t_out, side="right") - 1, 0, k - 2)
        frac = (t_out - t_in[idx]) / dt_s
        inner = vals[:, idx] + frac * (vals[:, idx + 1] - vals[:, idx])
        vel = (vals[:, -1] - vals[:, 0]) / (t_in[-1] - t_in[0])
        before = vals[:, :1] + (t_out - t_in[0])[None, :] * vel[:, None]
        out[:, :, axis] = np.where((t_out < t_in[0])[None, :], before, inner)
    return out


def resample_futures(future: np.ndarray, current: np.ndarray, dt_s: float, horizon_steps: int) -> np.ndarray:
    """Interpolate model-step futures to the request's time grid.

    Args:
        future: ``(H, S, T_model, 2)`` [m] positions at ``(t+1) * MODEL_STEP_S``.
        current: ``(H, 2)`` [m] positions now (t = 0).
        dt_s: requested step [s].
        horizon_steps: requested number of steps T.

    Returns:
        ``(H, S, T, 2)`` [m] at ``(t+1) * dt_s``; beyond the model horizon each
        sample continues at its last predicted velocity.
    """
    h, s, t_model, _ = future.shape
    knots = np.concatenate([np.broadcast_to(current[:, None, None, :], (h, s, 1, 2)), future], axis=2)
    t_knots = np.arange(t_model + 1) * MODEL_STEP_S
    t_query = (np.arange(horizon_steps) + 1) * dt_s
    idx = np.clip(np.searchsorted(t_knots, t_query, side="right") - 1, 0, t_model - 1)
    frac = ((t_query - t_knots[idx]) / MODEL_STEP_S)[None, None, :, None]
    # frac > 1 past the last knot: linear continuation of the last segment.
    out: np.ndarray = knots[:, :, idx] + frac * (knots[:, :, idx + 1] - knots[:, :, idx])
    return out


def predict_at_model_step(
    request: PredictionRequest,
    predictor: str,
    obs_len: int,
    sample_model_steps: Callable[[np.ndarray, int, int | None], np.ndarray],
) -> Prediction:
    """Sample futures for all walkers of ``request`` with a model that works at ``MODEL_STEP_S``.

    The histories are checked, resampled to the model's ``obs_len`` points, sampled by
    ``sample_model_steps(obs_W, samples, seed)`` (``(H, S, pred_len, 2)`` at the model's step)
    and resampled to the request's step and horizon.

    Raises:
        ValueError: histories not ``(H, K, 2)`` with K >= 1, or non-finite.
    """
    hist = checked_histories(request)
    empty = empty_prediction(request, hist.shape[0], predictor)
    if empty is not None:
        return empty
    obs = resample_histories(hist, request.dt_s, obs_len)
    future = sample_model_steps(obs, request.samples, request.seed)
    samples = resample_futures(future, hist[:, -1], request.dt_s, request.horizon_steps)
    return Prediction(samples_W=samples, dt_s=request.dt_s, predictor=predictor)
