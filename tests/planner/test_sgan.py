"""Social GAN predictor: shapes, pooling, resampling, determinism, weights files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.sgan import (
    DEFAULT_WEIGHTS,
    MODEL_STEP_S,
    SganPredictor,
    WeightsError,
    load_default_predictor,
    load_generator,
    resample_futures,
    resample_histories,
    save_weights,
)
from planner.prediction.sgan_model import FoldedDecoder, Generator, SganConfig


def _predictor(seed: int = 0) -> SganPredictor:
    torch.manual_seed(seed)
    return SganPredictor(Generator(SganConfig()).eval())


def _walkers(h: int, k: int, dt_s: float) -> np.ndarray:
    rng = np.random.default_rng(1)
    start = rng.uniform(-3.0, 3.0, size=(h, 2))
    vel = rng.normal(0.0, 1.0, size=(h, 2))
    t = (np.arange(k) - (k - 1)) * dt_s
    hist: np.ndarray = start[:, None] + t[None, :, None] * vel[:, None]
    return hist


def test_predictor_follows_protocol_and_shapes() -> None:
    predictor = _predictor()
    assert isinstance(predictor, Predictor)
    out = predictor.predict(PredictionRequest(_walkers(5, 33, 0.1), 0.1, 60, 7, seed=3))
    assert out.samples_W.shape == (5, 7, 60, 2)
    assert out.predictor == "sgan" and out.fallback_reason == ""
    assert np.all(np.isfinite(out.samples_W))


def test_empty_and_degenerate_requests() -> None:
    predictor = _predictor()
    assert predictor.predict(PredictionRequest(np.zeros((0, 5, 2)), 0.1, 10, 4)).samples_W.shape == (0, 4, 10, 2)
    single = predictor.predict(PredictionRequest(np.zeros((2, 1, 2)), 0.1, 10, 4, seed=0))
    assert single.samples_W.shape == (2, 4, 10, 2)


@pytest.mark.parametrize("bad", [np.zeros((3, 0, 2)), np.zeros((3, 4)), np.full((2, 4, 2), np.nan)])
def test_malformed_histories_raise(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        _predictor().predict(PredictionRequest(bad, 0.1, 10, 4))


def test_seeded_sampling_is_deterministic() -> None:
    predictor = _predictor()
    req = PredictionRequest(_walkers(4, 20, 0.1), 0.1, 30, 10, seed=11)
    a, b = predictor.predict(req).samples_W, predictor.predict(req).samples_W
    np.testing.assert_array_equal(a, b)
    c = predictor.predict(PredictionRequest(req.histories_W, 0.1, 30, 10, seed=12)).samples_W
    assert not np.allclose(a, c)


def test_prediction_is_translation_invariant() -> None:
    predictor = _predictor()
    hist = _walkers(3, 8, MODEL_STEP_S)
    shift = np.array([40.0, -7.0])
    a = predictor.predict(PredictionRequest(hist, MODEL_STEP_S, 12, 5, seed=2)).samples_W
    b = predictor.predict(PredictionRequest(hist + shift, MODEL_STEP_S, 12, 5, seed=2)).samples_W
    np.testing.assert_allclose(b - shift, a, atol=1e-4)


def test_pooling_is_permutation_equivariant_and_ignores_padding() -> None:
    torch.manual_seed(0)
    gen = Generator(SganConfig()).eval()
    obs = torch.randn(1, 4, 8, 2).cumsum(dim=2)
    mask = torch.ones(1, 4, dtype=torch.bool)
    with torch.no_grad():
        ctx = gen.encode(obs, mask)
        perm = torch.tensor([2, 0, 3, 1])
        ctx_perm = gen.encode(obs[:, perm], mask)
        torch.testing.assert_close(ctx_perm, ctx[:, perm])
        padded = torch.cat([obs, 100.0 * torch.randn(1, 2, 8, 2)], dim=1)
        pad_mask = torch.tensor([[True] * 4 + [False] * 2])
        torch.testing.assert_close(gen.encode(padded, pad_mask)[:, :4], ctx)
        # A neighbour that is present does change the others' context.
        assert not torch.allclose(gen.encode(padded, torch.ones(1, 6, dtype=torch.bool))[:, :4], ctx)


def test_resample_histories_recovers_a_straight_walk() -> None:
    dt = 0.1
    vel = np.array([1.2, -0.4])
    t = (np.arange(33) - 32) * dt
    hist = (np.array([5.0, 1.0]) + t[:, None] * vel)[None]
    out = resample_histories(hist, dt, 8)
    expected = np.array([5.0, 1.0]) + ((np.arange(8) - 7) * MODEL_STEP_S)[:, None] * vel
    np.testing.assert_allclose(out[0], expected, atol=1e-12)
    # A short (4-row) track is extrapolated back at its own velocity.
    np.testing.assert_allclose(resample_histories(hist[:, -4:], dt, 8)[0], expected, atol=1e-12)
    # A single row stands still.
    np.testing.assert_allclose(resample_histories(hist[:, -1:], dt, 8)[0], np.repeat(hist[:, -1], 8, 0))


def test_resample_futures_interpolates_and_extrapolates_linearly() -> None:
    vel = np.array([0.5, 1.0])
    current = np.array([[1.0, 2.0]])
    future = current[:, None, None] + ((np.arange(12) + 1) * MODEL_STEP_S)[None, None, :, None] * vel
    out = resample_futures(future, current, 0.1, 70)  # 7 s: past the 4.8 s model horizon
    expected = current[0] + ((np.arange(70) + 1) * 0.1)[:, None] * vel
    np.testing.assert_allclose(out[0, 0], expected, atol=1e-12)


def test_weights_round_trip(tmp_path: Path) -> None:
    predictor = _predictor(seed=5)
    path = tmp_path / "w.pt"
    save_weights(path, predictor.generator, {"seed": 5, "command": "test"})
    gen, meta = load_generator(path)
    assert meta == {"seed": 5, "command": "test"}
    req = PredictionRequest(_walkers(3, 10, 0.1), 0.1, 12, 4, seed=1)
    np.testing.assert_allclose(
        SganPredictor(gen).predict(req).samples_W, predictor.predict(req).samples_W, atol=1e-6
    )


def test_missing_and_corrupt_weights_raise_weights_error(tmp_path: Path) -> None:
    with pytest.raises(WeightsError, match="not found"):
        load_default_predictor(tmp_path / "absent.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match="cannot read"):
        load_default_predictor(garbage)
    other = tmp_path / "other.pt"
    torch.save({"something": torch.zeros(3)}, other)
    with pytest.raises(WeightsError, match="not a"):
        load_default_predictor(other)
    mismatched = tmp_path / "mismatched.pt"
    save_weights(mismatched, Generator(SganConfig(encoder_dim=16)), {})
    blob = torch.load(mismatched, weights_only=True)
    blob["config"]["encoder_dim"] = 32
    torch.save(blob, mismatched)
    with pytest.raises(WeightsError, match="do not fit"):
        load_default_predictor(mismatched)


def test_shipped_default_weights_load_with_provenance() -> None:
    predictor = load_default_predictor()
    assert DEFAULT_WEIGHTS.stat().st_size < 2_000_000
    assert predictor.meta["command"].startswith("peekpass train-predictor")
    assert predictor.meta["leave_out"] == "zara1"
    assert "crowds_zara01.txt" not in predictor.meta["train_files"]


def test_trained_default_beats_standing_still_on_a_straight_walk() -> None:
    """The shipped model has learned that walkers keep walking."""
    predictor = load_default_predictor()
    hist = _walkers(6, 8, MODEL_STEP_S)
    out = predictor.predict(PredictionRequest(hist, MODEL_STEP_S, 12, 20, seed=0)).samples_W
    vel = (hist[:, -1] - hist[:, -2]) / MODEL_STEP_S
    truth = hist[:, -1, None] + ((np.arange(12) + 1) * MODEL_STEP_S)[None, :, None] * vel[:, None]
    err = np.linalg.norm(out - truth[:, None], axis=-1).mean(axis=-1).min(axis=1)
    still = np.linalg.norm(hist[:, -1, None] - truth, axis=-1).mean(axis=-1)
    assert np.all(err < 0.3 * still)


def test_folded_decoder_matches_the_step_by_step_decoder() -> None:
    torch.manual_seed(2)
    gen = Generator(SganConfig()).eval()
    folded = FoldedDecoder(gen)
    obs = torch.randn(2, 5, 8, 2).cumsum(dim=2)
    mask = torch.tensor([[True] * 5, [True] * 3 + [False] * 2])
    with torch.no_grad():
        slow = gen(obs, mask, 6, generator=torch.Generator().manual_seed(9))
        fast = gen(obs, mask, 6, generator=torch.Generator().manual_seed(9), folded=folded)
    torch.testing.assert_close(fast, slow, atol=1e-5, rtol=1e-5)
