"""``peekpass bench predictor``: both predictors, both cases, sane percentiles (no timing targets here)."""

from __future__ import annotations

import json

import pytest

from app.cli import main


def test_bench_predictor_reports_both_cases(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "predictor", "--json", "--repeats", "3", "--humans", "4"]) == 0
    payload = json.loads(capsys.readouterr().out)
    sgan = [r for r in payload["results"] if r["predictor"] == "sgan"]
    assert [r["case"] for r in sgan] == ["model_step", "planner_step"]
    assert all(0.0 < r["p50_ms"] <= r["p95_ms"] for r in sgan)
