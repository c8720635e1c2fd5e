"""``peekpass bench planner``'s fail-safe rows: the standard scene's contingency ticks and the
scored scenes' ticks are counted as they are (counts and order only; the times are the benchmark's)."""

from __future__ import annotations

import json

import pytest

from app.cli import main


def test_the_standard_scene_runs_the_contingency_and_the_scored_scenes_score(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "planner", "--repeats", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["planner"] == "peek" and report["psi_samples"] == 256
    # 2 m/s, 2 m behind the walker: no candidate admissible, every timed tick the stored contingency.
    assert report["failsafe_contingency_ticks"] == 3 and report["failsafe_admissible_p50"] == 0.0
    assert 0.0 < report["failsafe_total_cpu_ms_p50"] <= report["failsafe_total_cpu_ms_p95"]
    # 0.5 m/s on the same scenes: some ticks score candidates, and only those are timed.
    assert report["scored_robot_speed_mps"] == 0.5
    assert 1 <= report["scored_ticks"] <= 3 and report["scored_candidates_p50"] > 0
    assert 0.0 < report["scored_cpu_ms_p50"] <= report["scored_cpu_ms_p95"]
    assert report["speedup_over_numpy_reference_p50"] > 0.0
