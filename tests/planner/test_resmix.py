"""Residual mixture predictor: the constant-velocity backbone, walker frames, invariances,
weights files, the shipped weights and the factory's fallback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.prediction import factory, resmix
from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor
from planner.prediction.resmix import (
    DEFAULT_WEIGHTS,
    ResmixConfig,
    ResmixPredictor,
    WeightsError,
    features,
    flip_signs,
    load_default_predictor,
    load_predictor,
    save_weights,
    walker_frames,
)

SMALL = ResmixConfig(hidden=8, components=3, rank=2)


def _layers(cfg: ResmixConfig, scale: float, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    dims = [cfg.feature_dim] + [cfg.hidden] * cfg.layers + [cfg.output_dim]
    return [(rng.normal(0.0, scale, (dims[i + 1], dims[i])), rng.normal(0.0, scale, dims[i + 1])) for i in range(len(dims) - 1)]


def _scene(h: int = 4, seed: int = 1) -> np.ndarray:
    """``(h, 8, 2)`` straight walks at 0.4 s."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-3.0, 3.0, size=(h, 2))
    vel = rng.normal(0.0, 1.0, size=(h, 2))
    t = (np.arange(8) - 7) * 0.4
    out: np.ndarray = start[:, None] + t[None, :, None] * vel[:, None]
    return out


def _rotate(points: np.ndarray, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    out: np.ndarray = points @ np.array([[c, -s], [s, c]]).T
    return out


def test_predictor_follows_protocol_and_shapes() -> None:
    predictor = ResmixPredictor(SMALL, _layers(SMALL, 0.3))
    assert isinstance(predictor, Predictor)
    hist = np.repeat(_scene(5), 1, axis=0)
    out = predictor.predict(PredictionRequest(hist, 0.4, 60, 7, seed=3))
    assert out.samples_W.shape == (5, 7, 60, 2)
    assert out.predictor == "resmix" and out.fallback_reason == ""
    assert np.all(np.isfinite(out.samples_W))
    again = predictor.predict(PredictionRequest(hist, 0.4, 60, 7, seed=3))
    np.testing.assert_array_equal(out.samples_W, again.samples_W)
    assert predictor.predict(PredictionRequest(np.zeros((0, 5, 2)), 0.1, 10, 4)).samples_W.shape == (0, 4, 10, 2)
    assert predictor.predict(PredictionRequest(np.zeros((2, 1, 2)), 0.1, 10, 4, seed=0)).samples_W.shape == (2, 4, 10, 2)


@pytest.mark.parametrize("bad", [np.zeros((3, 0, 2)), np.zeros((3, 4)), np.full((2, 4, 2), np.nan)])
def test_malformed_histories_raise(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        ResmixPredictor(SMALL, _layers(SMALL, 0.3)).predict(PredictionRequest(bad, 0.1, 10, 4))


def test_a_network_that_outputs_zero_predicts_constant_velocity_in_its_mean_sample() -> None:
    """The residual is relative to CVM-S's extrapolation: zero residual is exactly constant velocity."""
    zero = [(np.zeros_like(w), np.zeros_like(b)) for w, b in _layers(SMALL, 1.0)]
    predictor = ResmixPredictor(SMALL, zero)
    obs = _scene(3)
    samples = predictor.sample_model_steps(obs, 50, seed=0)
    step = obs[:, -1] - obs[:, -2]
    cv = obs[:, -1][:, None, :] + np.arange(1, 13)[None, :, None] * step[:, None, :]
    np.testing.assert_allclose(samples[:, 0], cv, atol=1e-9)
    # the other samples: only the diagonal noise at its initial level, centred on cv
    residual = samples[:, 1:] - cv[:, None]
    expected_std_m = np.sqrt(np.log1p(np.exp(-resmix.VARIANCE_OFFSET)) + resmix.MIN_VARIANCE_M2)
    assert abs(residual.std() / expected_std_m - 1.0) < 0.1
    assert np.abs(residual.mean(axis=(0, 1, 2))).max() < 0.05


def test_walker_frame_puts_the_last_step_on_the_x_axis() -> None:
    obs = _scene(4)
    origin, rot = walker_frames(obs)
    np.testing.assert_allclose(origin, obs[:, -1])
    local = np.einsum("hij,hj->hi", rot, obs[:, -1] - obs[:, -2])
    assert np.all(local[:, 0] > 0) and np.allclose(local[:, 1], 0.0, atol=1e-12)
    still = np.zeros((1, 8, 2))
    np.testing.assert_allclose(walker_frames(still)[1][0], np.eye(2))


def test_predictions_turn_with_the_scene() -> None:
    """Walker frames make the model rotation- and translation-invariant by construction."""
    predictor = ResmixPredictor(SMALL, _layers(SMALL, 0.3))
    obs = _scene(4)
    angle, shift = 1.1, np.array([5.0, -2.0])
    base = predictor.sample_model_steps(obs, 6, seed=4)
    moved = predictor.sample_model_steps(_rotate(obs, angle) + shift, 6, seed=4)
    np.testing.assert_allclose(moved, _rotate(base, angle) + shift, atol=1e-9)


def test_flip_signs_mirror_the_features_of_a_mirrored_scene() -> None:
    obs = _scene(5, seed=3)
    mirrored = obs * np.array([1.0, -1.0])
    np.testing.assert_allclose(features(mirrored, SMALL), features(obs, SMALL) * flip_signs(SMALL), atol=1e-12)


def test_neighbours_are_nearest_first_and_far_ones_are_left_out() -> None:
    cfg = ResmixConfig(neighbours=2)
    obs = np.zeros((4, 8, 2))
    obs[:, :, 0] = (np.arange(8) - 7) * 0.4  # everyone walks +x at 1 m/s
    obs[1, :, 1] += 3.0  # 3 m to the left of walker 0
    obs[2, :, 1] -= 1.5  # 1.5 m to its right: nearest
    obs[3, :, 1] += 50.0  # far away
    slots = features(obs, cfg)[0, 2 * 7 :].reshape(2, 5)
    np.testing.assert_allclose(slots[0], [0.0, -1.5 / 3.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(slots[1], [0.0, 1.0, 0.0, 0.0, 1.0], atol=1e-12)
    alone = features(obs[3:], cfg)[0, 2 * 7 :]
    assert not alone.any()


def test_weights_round_trip_and_bad_files(tmp_path: Path) -> None:
    layers = _layers(SMALL, 0.3)
    path = tmp_path / "w.npz"
    save_weights(path, SMALL, layers, {"command": "test"})
    loaded = load_predictor(path)
    assert loaded.cfg == SMALL and loaded.meta == {"command": "test"}
    obs = _scene(3)
    np.testing.assert_allclose(
        loaded.sample_model_steps(obs, 4, 0), ResmixPredictor(SMALL, layers).sample_model_steps(obs, 4, 0), atol=1e-5
    )
    with pytest.raises(WeightsError, match="not found"):
        load_predictor(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(WeightsError, match="cannot read"):
        load_predictor(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", format=np.array("something-else"))
    with pytest.raises(WeightsError, match="is not a"):
        load_predictor(tmp_path / "other.npz")
    save_weights(tmp_path / "short.npz", SMALL, layers[:-1], {})
    with pytest.raises(WeightsError, match="do not fit"):
        load_predictor(tmp_path / "short.npz")


def test_shipped_weights_load_with_their_training_command() -> None:
    predictor = load_default_predictor()
    assert predictor.meta["command"].startswith("peekpass train-predictor --model resmix")
    assert predictor.meta["leave_out"] == "zara1"
    assert DEFAULT_WEIGHTS.stat().st_size < 300_000
    out = predictor.predict(PredictionRequest(_scene(20), 0.4, 12, 20, seed=0))
    assert out.samples_W.shape == (20, 20, 12, 2)


def test_a_straight_walker_is_predicted_near_constant_velocity_by_the_shipped_model() -> None:
    """A lone walker at 1.2 m/s: the samples' mean ends within 1 m of CVM-S's 4.8 s point."""
    obs = np.zeros((1, 8, 2))
    obs[0, :, 0] = (np.arange(8) - 7) * 0.48
    samples = load_default_predictor().sample_model_steps(obs, 200, seed=0)
    cv = ConstantVelocityPredictor().predict(PredictionRequest(obs, 0.4, 12, 200, seed=0)).samples_W
    assert np.linalg.norm(samples[0, :, -1].mean(axis=0) - cv[0, :, -1].mean(axis=0)) < 1.0
    assert samples[0, :, -1, 0].mean() > 3.0  # it keeps walking forward


def test_factory_builds_resmix_and_falls_back_loudly_without_weights(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    assert "resmix" in factory.PREDICTORS
    assert isinstance(factory.make_predictor("resmix"), ResmixPredictor)
    monkeypatch.setattr(resmix, "DEFAULT_WEIGHTS", tmp_path / "gone.npz")
    fallback = factory.make_predictor("resmix")
    assert isinstance(fallback, factory.FallbackPredictor) and fallback.requested == "resmix"
    out = fallback.predict(PredictionRequest(_scene(2), 0.4, 5, 3, seed=0))
    assert out.predictor == "cv" and "resmix unavailable" in out.fallback_reason


def test_sample_zero_is_the_mixture_mean_and_the_rest_are_draws() -> None:
    predictor = ResmixPredictor(SMALL, _layers(SMALL, 0.3, seed=5))
    obs = _scene(3)
    logits, loc, _, _ = predictor.mixture(obs)
    weights = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
    origin, rot = walker_frames(obs)
    mean_local = resmix.cv_local(obs, rot, 12) + np.einsum("hm,hmtc->htc", weights, loc)
    expected = np.einsum("htj,hjk->htk", mean_local, rot) + origin[:, None]
    samples = predictor.sample_model_steps(obs, 4, seed=2)
    np.testing.assert_allclose(samples[:, 0], expected, atol=1e-9)
    plain = ResmixPredictor(SMALL, _layers(SMALL, 0.3, seed=5), mean_sample=False).sample_model_steps(obs, 4, seed=2)
    np.testing.assert_allclose(plain[:, 1:], samples[:, 1:])  # same draws, only sample 0 differs
    assert not np.allclose(plain[:, 0], samples[:, 0])
