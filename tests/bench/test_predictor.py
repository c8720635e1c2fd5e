"""``peekpass bench predictor`` and ``bench planner --predictor``: every predictor, both cases,
sane percentiles (no timing targets here: those are the benchmark's output, not a test)."""

from __future__ import annotations

import json

import pytest

from app.cli import main


def test_bench_predictor_reports_both_cases(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "predictor", "--json", "--repeats", "3", "--humans", "4"]) == 0
    payload = json.loads(capsys.readouterr().out)
    for name in ("sgan", "resmix", "cv"):
        rows = [r for r in payload["results"] if r["predictor"] == name]
        assert [r["case"] for r in rows] == ["model_step", "planner_step"], name
        assert all(0.0 < r["p50_ms"] <= r["p95_ms"] for r in rows)
    assert set(payload["meets_target"]) == {"sgan", "resmix"}
    assert payload["target_p50_ms"] == {"sgan": 6.0, "resmix": 3.0}


def test_bench_planner_runs_the_chosen_predictor(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "planner", "--predictor", "resmix", "--repeats", "2", "--humans", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["planner"] == "peek" and report["predictor"] == "resmix" and report["human_samples"] == 60
    assert main(["bench", "planner", "--planner", "psmm", "--predictor", "resmix", "--repeats", "1"]) == 2
    assert "takes no predictor" in capsys.readouterr().err
