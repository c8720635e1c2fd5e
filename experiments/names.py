"""Registry names as pydantic field types: one check, one error text, for every model that takes a name.

``app.settings.Settings`` and ``experiments.tuning.grid.TuningSpec`` both take a
scenario and a planner name; the settings also take a predictor and a rear
model. Each type here rejects a name its registry does not hold with
``unknown <what> '<name>'; valid: <names>``. The registries are imported when a
value is checked, not when this module is, so importing a settings model stays
cheap and free of import cycles.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Annotated

from pydantic import AfterValidator

__all__ = ["PlannerName", "PredictorName", "RearModelName", "ScenarioName"]


def _one_of(value: str, names: Iterable[str], what: str) -> str:
    names = tuple(names)
    if value not in names:
        raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(names)}")
    return value


def _scenario(value: str) -> str:
    # start-up cost: the registry is loaded when a name is checked, not with the settings model
    from sim.scenarios import SCENARIOS

    return _one_of(value, SCENARIOS, "scenario")


def _planner(value: str) -> str:
    # start-up cost: the registry is loaded when a name is checked, not with the settings model
    from planner.registry import PLANNERS

    return _one_of(value, PLANNERS, "planner")


def _predictor(value: str) -> str:
    # start-up cost: the registry is loaded when a name is checked, not with the settings model
    from planner.prediction.factory import PREDICTORS

    return _one_of(value, PREDICTORS, "predictor")


def _rear_model(value: str) -> str:
    # start-up cost: the registry is loaded when a name is checked, not with the settings model
    from planner.prediction.rear_yield import REAR_MODELS

    return _one_of(value, REAR_MODELS, "rear model")


ScenarioName = Annotated[str, AfterValidator(_scenario)]
"""A name of ``sim.scenarios.SCENARIOS``."""
PlannerName = Annotated[str, AfterValidator(_planner)]
"""A name of ``planner.registry.PLANNERS``."""
PredictorName = Annotated[str, AfterValidator(_predictor)]
"""A name of ``planner.prediction.factory.PREDICTORS``."""
RearModelName = Annotated[str, AfterValidator(_rear_model)]
"""A name of ``planner.prediction.rear_yield.REAR_MODELS``."""
