"""Predictors by name, with an explicit fallback to constant velocity.

``make_predictor("cv")`` gives the CVM-S predictor (Schöller et al. 2020).
``make_predictor("sgan")`` imports the Social GAN predictor (Gupta et al.
2018) and ``make_predictor("resmix")`` the residual mixture over constant
velocity (``planner.prediction.resmix``) only when asked; if one cannot be
built (missing or corrupt weights, a missing dependency) the CV predictor is
returned wrapped so that every prediction says why it is a fallback, and a
warning is logged: never silent.
"""

from __future__ import annotations

import importlib
import logging
from typing import Any

from planner.prediction.base import Prediction, PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor

log = logging.getLogger(__name__)

#: Valid predictor names.
PREDICTORS = ("cv", "sgan", "resmix")

#: The learned predictors: name -> module with ``load_default_predictor(**kwargs)``.
LEARNED = {"sgan": "planner.prediction.sgan", "resmix": "planner.prediction.resmix"}


class UnknownPredictorError(ValueError):
    """No predictor is registered under the requested name."""


class FallbackPredictor:
    """Wraps a predictor and stamps every prediction with why it stands in for another.

    Args:
        inner: the predictor that actually runs.
        reason: why the requested predictor is not used.
        requested: name of the predictor that was asked for.
    """

    def __init__(self, inner: Predictor, reason: str, requested: str) -> None:
        self.inner = inner
        self.reason = reason
        self.requested = requested
        self.name = inner.name

    def predict(self, request: PredictionRequest) -> Prediction:
        out = self.inner.predict(request)
        return Prediction(
            samples_W=out.samples_W,
            dt_s=out.dt_s,
            predictor=out.predictor,
            fallback_reason=self.reason,
        )


def make_predictor(name: str, **kwargs: Any) -> Predictor:
    """Build the predictor called ``name`` (one of :data:`PREDICTORS`).

    Keyword arguments go to the chosen predictor's constructor / loader.

    Raises: UnknownPredictorError for any other name.
    """
    if name == "cv":
        return ConstantVelocityPredictor(**kwargs)
    if name in LEARNED:
        try:
            module = importlib.import_module(LEARNED[name])
            predictor: Predictor = module.load_default_predictor(**kwargs)
            return predictor
        except Exception as exc:  # any failure to build it falls back, loudly
            reason = f"{name} unavailable ({type(exc).__name__}: {exc}); using cv"
            log.warning("predictor fallback: %s", reason)
            return FallbackPredictor(ConstantVelocityPredictor(), reason, requested=name)
    raise UnknownPredictorError(f"unknown predictor {name!r}; valid predictors: {', '.join(PREDICTORS)}")
