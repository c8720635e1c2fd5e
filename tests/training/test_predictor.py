"""Trajectory files, windows, metrics, and the train/eval commands on synthetic walkers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.stats import gaussian_kde

from app.cli import main
from planner.prediction.base import Prediction, PredictionRequest
from planner.prediction.sgan import SganPredictor, load_generator
from planner.prediction.sgan_model import Generator, SganConfig
from training.metrics import evaluate, kde_log_density
from training.sgan_training import TrainConfig, train_sgan
from training.trajectories import (
    SCENES,
    TrajectoryFormatError,
    data_files,
    iter_batches,
    load_windows,
    read_track_file,
    split_leave_out,
    windows_of,
)


def write_walkers(path: Path, peds: int = 6, frames: int = 40, seed: int = 0, gap_ped: int | None = None) -> None:
    """Straight walkers in the four-column format, frame ids stepping by 10."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(peds):
        start = rng.uniform(-5.0, 5.0, 2)
        vel = rng.normal(0.0, 0.5, 2)  # m per 0.4 s step
        for f in range(frames):
            if p == gap_ped and f == frames // 2:
                continue
            x, y = start + f * vel
            rows.append(f"{f * 10}\t{p + 1}\t{x:.3f}\t{y:.3f}")
    path.write_text("\n".join(rows) + "\n")


class Oracle:
    """Predicts the truth for windows of straight walkers (constant velocity, no noise)."""

    name = "oracle"

    def predict(self, request: PredictionRequest) -> Prediction:
        h = request.histories_W
        vel = h[:, -1] - h[:, -2]
        steps = np.arange(1, request.horizon_steps + 1)
        fut = h[:, -1, None] + steps[None, :, None] * vel[:, None]
        return Prediction(np.repeat(fut[:, None], request.samples, axis=1), request.dt_s, self.name)


def test_read_track_file_builds_a_step_grid(tmp_path: Path) -> None:
    f = tmp_path / "walk.txt"
    write_walkers(f, peds=3, frames=25, gap_ped=1)
    track = read_track_file(f)
    assert track.positions.shape == (25, 3, 2)
    assert np.isnan(track.positions[12, 1]).all()
    windows = windows_of(track, 20)
    assert len(windows) == 6
    # The pedestrian with a missing frame is in no window that spans the gap.
    assert all(w.shape == (2, 20, 2) for w in windows)


@pytest.mark.parametrize(
    ("text", "match"),
    [("1\t2\t3\n", "4 columns"), ("0\t1\tx\t2\n10\t1\t1\t2\n", "non-numeric"), ("0\t1\t1\t1\n", "two distinct")],
)
def test_bad_files_raise_a_format_error(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(TrajectoryFormatError, match=match):
        read_track_file(f)


def test_leave_one_scene_out_split(tmp_path: Path) -> None:
    files = [tmp_path / f"{stem}.txt" for stems in SCENES.values() for stem in stems]
    files.append(tmp_path / "crowds_zara03_train.txt")
    train, held = split_leave_out(files, "univ")
    assert sorted(f.stem for f in held) == ["students001", "students003"]
    assert len(train) == len(files) - 2
    with pytest.raises(TrajectoryFormatError, match="valid scenes"):
        split_leave_out(files, "zara2")
    with pytest.raises(TrajectoryFormatError, match="needs files"):
        split_leave_out(files[1:], "eth")


def test_batches_pad_and_rotate_without_changing_shapes() -> None:
    rng = np.random.default_rng(0)
    windows = [rng.normal(size=(n, 20, 2)) for n in (1, 3, 3, 5, 2)]
    batches = list(iter_batches(windows, max_humans=6, rng=rng))
    assert sum(int(m.sum()) for _, m in batches) == 14
    for traj, mask in batches:
        assert traj.shape[0] * traj.shape[1] <= 6 or traj.shape[0] == 1
        assert np.all(traj[~mask] == 0.0)
    # Rotation about the centroid keeps every pairwise distance.
    w = windows[3]
    (traj, mask), = iter_batches([w], max_humans=6, rng=rng)
    d0 = np.linalg.norm(w[:, None] - w[None], axis=-1)
    d1 = np.linalg.norm(traj[0][:, None] - traj[0][None], axis=-1)
    np.testing.assert_allclose(d1, d0, atol=1e-4)


def test_kde_log_density_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(4, 20, 2)) * [0.5, 0.2]
    truth = rng.normal(size=(4, 2)) * 0.3
    ours = kde_log_density(samples, truth)
    ref = [gaussian_kde(s.T).logpdf(t[:, None])[0] for s, t in zip(samples, truth, strict=True)]
    np.testing.assert_allclose(ours, ref, atol=1e-3)


def test_metrics_are_zero_for_an_oracle_and_positive_otherwise(tmp_path: Path) -> None:
    f = tmp_path / "walk.txt"
    write_walkers(f)
    windows = load_windows([f])
    perfect = evaluate(Oracle(), windows, samples=3)
    # Positions are stored to the millimetre, so the oracle is exact only up to that rounding.
    assert perfect.min_ade_m < 0.02 and perfect.min_fde_m < 0.03 and perfect.joint_min_fde_m < 0.03
    torch.manual_seed(0)
    untrained = evaluate(SganPredictor(Generator(SganConfig()).eval()), windows, samples=3)
    assert untrained.min_ade_m > 0.05
    assert untrained.joint_min_ade_m >= untrained.min_ade_m
    assert untrained.min_fde_m >= untrained.min_ade_m


def test_short_training_is_seeded_and_learns(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    f = tmp_path / "walk.txt"
    write_walkers(f, peds=8, frames=60)
    windows = load_windows([f])
    cfg = TrainConfig(epochs=15, seed=4, variety_k=4, max_humans=64, lr=5e-3)
    gen_a, report = train_sgan(windows, cfg, progress=False)
    gen_b, _ = train_sgan(windows, cfg, progress=False)
    for (name, a), b in zip(gen_a.state_dict().items(), gen_b.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, msg=f"parameter {name} differs between seeded runs")
    torch.manual_seed(4)
    before = evaluate(SganPredictor(Generator(SganConfig()).eval()), windows, samples=4)
    after = evaluate(SganPredictor(gen_a), windows, samples=4)
    assert report.steps > 0
    assert after.min_ade_m < 0.5 * before.min_ade_m


def test_train_and_eval_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("planner.prediction.cv")
    data = tmp_path / "data"
    data.mkdir()
    write_walkers(data / "crowds_zara01.txt", seed=1)
    write_walkers(data / "other_scene.txt", seed=2)
    out = tmp_path / "w.pt"
    code = main(["train-predictor", "--data", str(data), "--leave-out", "zara1", "--epochs", "1", "--out", str(out)])
    assert code == 0
    _, meta = load_generator(out)
    assert meta["leave_out"] == "zara1" and meta["train_files"] == ["other_scene.txt"] and meta["seed"] == 0
    capsys.readouterr()
    code = main(["eval-predictor", "--data", str(data / "crowds_zara01.txt"), "--weights", str(out), "--samples", "5", "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert [r["predictor"] for r in payload["results"]] == ["sgan", "cv"]
    assert payload["scenes"] == ["zara1"]
    assert all(r["humans"] > 0 and r["kde_nll"] == r["kde_nll"] for r in payload["results"])


def test_commands_reject_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    short = tmp_path / "short.txt"
    write_walkers(short, frames=10)
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 2\n")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00garbage")
    cases = [
        (["train-predictor", "--data", str(short)], "shorter than"),
        (["eval-predictor", "--data", str(bad)], "4 columns"),
        (["train-predictor", "--data", str(tmp_path / "absent")], "no such file"),
        (["train-predictor", "--data", str(tmp_path), "--leave-out", "mars"], "unknown scene"),
        (["eval-predictor", "--data", str(_long(tmp_path)), "--weights", str(corrupt)], "cannot read"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err


def _long(tmp_path: Path) -> Path:
    f = tmp_path / "long" / "walk.txt"
    f.parent.mkdir(exist_ok=True)
    write_walkers(f)
    return f


def test_real_scenes_parse_into_windows(shared_dir: Path) -> None:
    files = data_files(shared_dir / "data" / "eth_ucy")
    assert not any("zara02" in f.name for f in files)
    for scene in SCENES:
        _, held = split_leave_out(files, scene)
        windows = load_windows(held)
        assert len(windows) > 300
        steps = np.linalg.norm(np.diff(np.concatenate(windows, axis=0), axis=1), axis=-1)
        assert np.median(steps) < 1.0  # metres per 0.4 s: walking speed, not pixels


def test_simulator_export_is_trainable_data(tmp_path: Path) -> None:
    from training.sim_export import export_sim_tracks

    out = tmp_path / "sim" / "hallway.txt"
    rows = export_sim_tracks(out, "hallway-25", seeds=(0, 1), duration_s=12.0)
    assert rows > 0
    windows = load_windows(data_files(out.parent))
    assert windows
    steps = np.linalg.norm(np.diff(np.concatenate(windows, axis=0), axis=1), axis=-1)
    assert 0.0 < np.median(steps) < 1.5  # metres per 0.4 s
