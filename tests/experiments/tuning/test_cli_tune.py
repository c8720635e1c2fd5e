"""``peekpass tune``: the front as JSON, bad flags named, resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import build_parser, main
from experiments.tuning.cli import DB_NAME, spec_from_args
from experiments.tuning.store import TuningStore


def _tune(tmp_path: Path, *extra: str) -> list[str]:
    return ["tune", "--scenario", "overtake", "--range", "alpha_peek=0.1:0.5:2", "--range", "eps_peek=0:0.1:2",
            "--seeds", "1", "--max-time", "12", "--out", str(tmp_path), *extra]


def test_tune_prints_every_setting_and_the_front_as_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*_tune(tmp_path), "--json", "--safety", "min_distance_m"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["status"], out["total"], out["done"], out["safety"]) == ("succeeded", 4, 4, "min_distance_m")
    assert [p["setting"] for p in out["points"]] == [
        {"alpha_peek": 0.1, "eps_peek": 0.0}, {"alpha_peek": 0.1, "eps_peek": 0.1},
        {"alpha_peek": 0.5, "eps_peek": 0.0}, {"alpha_peek": 0.5, "eps_peek": 0.1}]
    assert out["front"] == [p for p in out["points"] if p["on_front"]] != []
    assert TuningStore(tmp_path / DB_NAME).get_job(out["job"]) is not None


@pytest.mark.parametrize(("flags", "named"), [
    (["--seeds", "1001"], "--seeds"),
    (["--range", "alpha_peek=0.1:2:3"], "alpha_peek=2"),
    (["--range", "alpha_peek:0.1"], "NAME=LO:HI:N"),
    (["--safety", "speediness"], "late_detections"),
])
def test_bad_flags_exit_2_naming_them(tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str],
                                      named: str) -> None:
    args = ["tune", "--scenario", "overtake", "--range", "eps_peek=0:0.1:2", "--out", str(tmp_path), *flags]
    assert main(args) == 2
    assert named in capsys.readouterr().err


@pytest.mark.slow
def test_resume_finishes_an_interrupted_job(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = TuningStore(tmp_path / DB_NAME, owner="gone")
    job = store.create_job(spec_from_args(build_parser().parse_args(_tune(tmp_path))))
    store.finish_job(job.job_id, "interrupted", "test")
    assert main(["tune", "--out", str(tmp_path), "--resume", job.job_id, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["job"], out["status"], out["done"]) == (job.job_id, "succeeded", 4)
    assert main(["tune", "--out", str(tmp_path), "--resume", job.job_id]) == 2
