"""The peek planner runs with every predictor, and hands the learned ones the 2.8 s of
history they were trained on."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from planner.peek_pass import HISTORY_S, make_peek_planner
from planner.prediction.base import Prediction, PredictionRequest
from planner.prediction.factory import PREDICTORS
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation


def _obs(time_s: float = 0.0) -> Any:
    return hallway_observation(RobotState(5.0, -0.75, 0.0, 1.0), (Walker(7.0, -0.75, 0.5), Walker(12.0, 0.75, -1.0)),
                               goal_x_m=48.0, time_s=time_s)


@pytest.mark.parametrize("name", PREDICTORS)
def test_the_planner_plans_with_each_predictor(name: str) -> None:
    planner = make_peek_planner(predictor=name)
    result = planner.plan(_obs())
    assert result.chosen is not None and result.command.is_finite()
    assert planner.predictor_name == name and "fallback" not in result.reason
    assert np.asarray(result.predicted_W).shape == (2, 20, 30, 2)


class Recorder:
    name = "resmix"

    def __init__(self) -> None:
        self.requests: list[PredictionRequest] = []

    def predict(self, request: PredictionRequest) -> Prediction:
        self.requests.append(request)
        h = request.histories_W
        samples = np.repeat(h[:, None, -1:, :], request.samples, axis=1).repeat(request.horizon_steps, axis=2)
        return Prediction(samples, request.dt_s, self.name)


def test_learned_predictors_get_the_2_8_s_of_history_they_were_trained_on(monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.peek_pass as peek_pass

    recorder = Recorder()
    monkeypatch.setattr(peek_pass, "make_predictor", lambda name: recorder)
    planner = make_peek_planner(predictor="resmix")
    obs = _obs()
    planner.plan(obs)
    hist = recorder.requests[-1].histories_W
    assert HISTORY_S == pytest.approx(2.8)
    assert hist.shape == (2, 29, 2)  # 2.8 s at the 0.1 s step, newest last
    np.testing.assert_allclose(hist[:, -1], [t.position_W for t in obs.tracks])
    # a walker at 0.5 m/s was 1.4 m behind its position 2.8 s ago
    np.testing.assert_allclose(hist[0, -1, 0] - hist[0, 0, 0], 0.5 * 2.8, atol=1e-6)
