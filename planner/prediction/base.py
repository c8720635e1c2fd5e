"""The ``Predictor`` protocol: tracked human histories in, sampled futures out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class PredictionRequest:
    """Input for one prediction call.

    Attributes:
        histories_W: ``(H, K, 2)`` [m] observed positions, oldest first, spaced ``dt_s``.
        dt_s: spacing of the histories and of the returned samples [s].
        horizon_steps: number of future steps T to predict.
        samples: number of samples S per human.
        seed: seed for the sampling noise (None: nondeterministic).
    """

    histories_W: np.ndarray
    dt_s: float
    horizon_steps: int
    samples: int
    seed: int | None = None


@dataclass(frozen=True)
class Prediction:
    """Sampled futures.

    Attributes:
        samples_W: ``(H, S, T, 2)`` [m], step t at time ``(t+1) * dt_s`` after now.
        dt_s: step of the samples [s].
        predictor: name of the predictor that actually produced them.
        fallback_reason: non-empty when a fallback predictor was used instead.
    """

    samples_W: np.ndarray
    dt_s: float
    predictor: str
    fallback_reason: str = ""


@runtime_checkable
class Predictor(Protocol):
    name: str

    def predict(self, request: PredictionRequest) -> Prediction: ...


def checked_histories(request: PredictionRequest) -> np.ndarray:
    """``request.histories_W`` as float64 ``(H, K, 2)``: the learned predictors' input check.

    Raises:
        ValueError: histories not ``(H, K, 2)`` with K >= 1, or non-finite.
    """
    hist = np.asarray(request.histories_W, dtype=np.float64)
    if hist.ndim != 3 or hist.shape[2] != 2 or hist.shape[1] < 1:
        raise ValueError(f"histories_W must be (H, K>=1, 2), got {hist.shape}")
    if not np.all(np.isfinite(hist)):
        raise ValueError("histories_W holds non-finite values")
    return hist


def empty_prediction(request: PredictionRequest, humans: int, predictor: str) -> Prediction | None:
    """The all-zero ``(H, S, T, 2)`` prediction when there is nothing to sample (no human, no
    step or no sample), else None."""
    if humans == 0 or request.horizon_steps == 0 or request.samples == 0:
        return Prediction(np.zeros((humans, request.samples, request.horizon_steps, 2)), request.dt_s, predictor)
    return None
