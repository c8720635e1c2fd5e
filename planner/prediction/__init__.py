"""Sampled human-motion prediction behind one ``Predictor`` protocol."""

from planner.prediction.base import Prediction, PredictionRequest, Predictor

__all__ = ["Prediction", "PredictionRequest", "Predictor"]
