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
