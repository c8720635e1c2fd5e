"""Training the residual mixture: the torch twin matches the numpy predictor, a tiny run
learns and stops early, the train/eval commands, and the shipped model on real data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from app.cli import main
from planner.prediction.cv import ConstantVelocityPredictor
from planner.prediction.resmix import (
    ResmixConfig,
    ResmixPredictor,
    load_default_predictor,
    load_predictor,
)
from tests.training.test_predictor import write_walkers
from training.metrics import evaluate
from training.resmix_training import (
    ResmixNet,
    ResmixTrainConfig,
    examples_of,
    split_windows,
    train_resmix,
)
from training.trajectories import (
    data_files,
    load_windows,
    read_track_file,
    split_leave_out,
    windows_of,
)

TINY = ResmixConfig(hidden=16, components=2, rank=1)


def test_torch_twin_and_numpy_predictor_give_the_same_mixture() -> None:
    torch.manual_seed(0)
    net = ResmixNet(TINY)
    rng = np.random.default_rng(0)
    obs = rng.normal(0.0, 2.0, size=(3, 8, 2)).cumsum(axis=1) * 0.2
    feats = torch.as_tensor(examples_of([np.concatenate([obs, obs[:, -1:].repeat(12, 1)], 1)], TINY)[0])
    dist = net.distribution(feats)
    logits, loc, _factor, _diag = ResmixPredictor(TINY, net.layer_arrays()).mixture(obs)
    np.testing.assert_allclose(dist.mixture_distribution.logits.detach().numpy(),
                               logits - np.log(np.exp(logits).sum(1, keepdims=True)), atol=1e-5)
    np.testing.assert_allclose(dist.component_distribution.loc.detach().numpy(), loc.reshape(3, 2, -1), atol=1e-5)


def test_residual_target_of_a_straight_walker_is_zero() -> None:
    w = np.zeros((1, 20, 2))
    w[0, :, 0] = np.arange(20) * 0.5
    w[0, :, 1] = np.arange(20) * 0.2
    feats, targets = examples_of([w], TINY)
    assert feats.shape == (1, TINY.feature_dim) and targets.shape == (1, 24)
    np.testing.assert_allclose(targets, 0.0, atol=1e-5)


def test_validation_is_the_end_of_each_file_with_a_gap() -> None:
    per_file = [[np.full((1, 20, 2), float(i)) for i in range(100)], [np.full((1, 20, 2), 100.0 + i) for i in range(40)]]
    train, val = split_windows(per_file, 0.25, gap=20)
    assert [float(w[0, 0, 0]) for w in val] == [*map(float, range(75, 100)), *map(float, range(130, 140))]
    assert [float(w[0, 0, 0]) for w in train] == [*map(float, range(55)), *map(float, range(100, 110))]


def test_a_tiny_run_is_seeded_learns_and_keeps_the_best_epoch(tmp_path: Path) -> None:
    for seed in (1, 2):
        write_walkers(tmp_path / f"s{seed}.txt", peds=6, frames=120, seed=seed)
    per_file = [windows_of(read_track_file(f)) for f in sorted(tmp_path.glob("*.txt"))]
    cfg = ResmixTrainConfig(max_epochs=4, patience=2, model=TINY, batch_size=64)
    net_a, report = train_resmix(per_file, cfg, progress=False)
    net_b, _ = train_resmix(per_file, cfg, progress=False)
    for (wa, ba), (wb, bb) in zip(net_a.layer_arrays(), net_b.layer_arrays(), strict=True):
        np.testing.assert_array_equal(wa, wb)
        np.testing.assert_array_equal(ba, bb)
    assert 1 <= report.best_epoch <= report.epochs <= 4
    assert report.train_examples > 0 and report.val_examples > 0
    untrained = ResmixNet(TINY)
    xv, yv = examples_of([w for wins in per_file for w in wins[-10:]], TINY)
    with torch.no_grad():
        before = float(-untrained.distribution(torch.as_tensor(xv)).log_prob(torch.as_tensor(yv)).mean())
        after = float(-net_a.distribution(torch.as_tensor(xv)).log_prob(torch.as_tensor(yv)).mean())
    assert after < before


def test_train_and_eval_commands_for_resmix(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / "data"
    data.mkdir()
    write_walkers(data / "crowds_zara01.txt", seed=1, frames=60)
    write_walkers(data / "other_scene.txt", seed=2, frames=120)
    out = tmp_path / "w.npz"
    argv = ["train-predictor", "--model", "resmix", "--data", str(data), "--leave-out", "zara1", "--epochs", "2", "--out", str(out)]
    assert main(argv) == 0
    meta = load_predictor(out).meta
    assert meta["leave_out"] == "zara1" and meta["train_files"] == ["other_scene.txt"]
    assert meta["command"].startswith("peekpass ") and meta["report"]["epochs"] <= 2
    capsys.readouterr()
    argv = ["eval-predictor", "--data", str(data / "crowds_zara01.txt"), "--predictor", "resmix", "--weights", str(out),
            "--samples", "5", "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [r["predictor"] for r in payload["results"]] == ["resmix", "cv"]
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"junk")
    assert main(["eval-predictor", "--data", str(data), "--predictor", "resmix", "--weights", str(corrupt)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_shipped_model_beats_cvm_s_on_the_scene_it_never_saw(shared_dir: Path) -> None:
    """Zara1 (held out of the shipped weights), every 8th window: best-of-20 ADE/FDE and KDE NLL."""
    _, held = split_leave_out(data_files(shared_dir / "data" / "eth_ucy"), "zara1")
    windows = load_windows(held)[::8]
    learned = evaluate(load_default_predictor(), windows)
    cv = evaluate(ConstantVelocityPredictor(), windows)
    assert learned.min_ade_m < cv.min_ade_m and learned.min_fde_m < cv.min_fde_m
    assert learned.kde_nll < cv.kde_nll
