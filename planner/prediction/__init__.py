"""Sampled human-motion prediction behind one ``Predictor`` protocol."""

from planner.prediction.base import PredictionRequest, Predictor, Prediction

__all__ = ["Prediction", "PredictionRequest", "Predictor"]
