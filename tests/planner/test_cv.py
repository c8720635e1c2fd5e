"""CVM-S constant-velocity prediction and the predictor factory."""

from __future__ import annotations

import logging
import sys
import types

import numpy as np
import pytest

from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor
from planner.prediction.factory import FallbackPredictor, UnknownPredictorError, make_predictor


def _request(seed: int | None = 3) -> PredictionRequest:
    hist = np.array([[[0.0, 0.0], [0.1, 0.0]], [[5.0, 1.0], [5.0, 1.0]]])  # walking +x at 1 m/s; standing
    return PredictionRequest(histories_W=hist, dt_s=0.1, horizon_steps=30, samples=200, seed=seed)


def test_cv_samples_follow_the_last_velocity_with_spread_growing_in_time() -> None:
    pred = ConstantVelocityPredictor().predict(_request())
    assert isinstance(ConstantVelocityPredictor(), Predictor)
    assert pred.samples_W.shape == (2, 200, 30, 2)
    assert pred.predictor == "cv" and pred.fallback_reason == ""
    walker = pred.samples_W[0]
    mean_end = walker[:, -1].mean(axis=0)
    assert mean_end[0] == pytest.approx(0.1 + 3.0, abs=0.15)
    assert abs(mean_end[1]) < 0.15
    spread = walker.std(axis=0).sum(axis=-1)  # (T,)
    assert np.all(np.diff(spread) > 0.0)
    np.testing.assert_allclose(pred.samples_W[1], np.broadcast_to([5.0, 1.0], (200, 30, 2)), atol=1e-12)


def test_cv_is_deterministic_under_a_seed() -> None:
    a = ConstantVelocityPredictor().predict(_request(7)).samples_W
    b = ConstantVelocityPredictor().predict(_request(7)).samples_W
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        ConstantVelocityPredictor(heading_sigma_rad=-1.0)


def test_factory_builds_cv_and_refuses_unknown_names() -> None:
    assert isinstance(make_predictor("cv"), ConstantVelocityPredictor)
    with pytest.raises(UnknownPredictorError, match="cv, sgan"):
        make_predictor("oracle")


def test_sgan_failure_falls_back_to_cv_loudly(monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    broken = types.ModuleType("planner.prediction.sgan")

    def load_default_predictor(**_: object) -> Predictor:
        raise FileNotFoundError("weights missing")

    broken.load_default_predictor = load_default_predictor  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "planner.prediction.sgan", broken)
    with caplog.at_level(logging.WARNING):
        predictor = make_predictor("sgan")
    assert isinstance(predictor, FallbackPredictor)
    assert "weights missing" in caplog.text
    out = predictor.predict(_request())
    assert out.predictor == "cv"
    assert "weights missing" in out.fallback_reason


def _walker_request(speed_mps: float) -> PredictionRequest:
    hist = np.array([[[0.0, 0.0], [speed_mps * 0.1, 0.0]]])
    return PredictionRequest(histories_W=hist, dt_s=0.1, horizon_steps=30, samples=400, seed=5)


def test_noise_caps_bound_the_spread_of_a_runner_and_leave_a_walker_alone() -> None:
    plain = ConstantVelocityPredictor()
    capped = ConstantVelocityPredictor(lateral_sigma_cap_mps=0.15, speed_sigma_cap_mps=0.15)
    # A 1 m/s walker's heading noise gives 0.15 m/s sideways: under the cap, nothing changes.
    slow = _walker_request(1.0)
    np.testing.assert_array_equal(plain.predict(slow).samples_W, capped.predict(slow).samples_W)
    # A 3 m/s runner: plain CVM-S spreads three times as far sideways and along the way.
    fast = _walker_request(3.0)
    end_plain = plain.predict(fast).samples_W[0, :, -1]
    end_capped = capped.predict(fast).samples_W[0, :, -1]
    assert end_plain.std(axis=0)[1] > 2.5 * end_capped.std(axis=0)[1]
    assert end_plain.std(axis=0)[0] > 2.5 * end_capped.std(axis=0)[0]
    # the capped sideways spread after 3 s is what 0.15 m/s (offset) plus the walk gives a 1 m/s walker, x3 s
    end_slow = plain.predict(slow).samples_W[0, :, -1]
    assert end_capped.std(axis=0)[1] == pytest.approx(end_slow.std(axis=0)[1], rel=0.05)
    assert end_capped.mean(axis=0)[0] == pytest.approx(0.3 + 9.0, abs=0.1)
    with pytest.raises(ValueError, match="lateral_sigma_cap_mps"):
        ConstantVelocityPredictor(lateral_sigma_cap_mps=-1.0)


@pytest.mark.parametrize("caps", [(None, None), (0.15, 0.15)])
def test_the_compiled_cv_samples_equal_predict_value_for_value(caps: tuple[float | None, float | None]) -> None:
    rng = np.random.default_rng(11)
    predictor = ConstantVelocityPredictor(lateral_sigma_cap_mps=caps[0], speed_sigma_cap_mps=caps[1])
    hist = np.cumsum(rng.normal(0.0, 0.15, size=(9, 29, 2)), axis=1) + rng.uniform(-10, 10, size=(9, 1, 2))
    hist[3, -2:] = hist[3, -1]  # one standing walker
    request = PredictionRequest(histories_W=hist, dt_s=0.1, horizon_steps=30, samples=20, seed=42)
    expected = predictor.predict(request).samples_W
    got = predictor.predict_compiled(hist[:, -1], hist[:, -2], 0.1, 20, 30, 42)
    assert got.shape == (9, 20, 30, 2)
    np.testing.assert_array_equal(got, expected)
    assert predictor.predict_compiled(np.zeros((0, 2)), np.zeros((0, 2)), 0.1, 20, 30, 42).shape == (0, 20, 30, 2)
