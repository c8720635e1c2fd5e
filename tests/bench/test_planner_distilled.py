"""``peekpass bench planner --planner distilled``: the report's keys and counts, standard scene and held-out
scenes, never its timings (those are the benchmark's output, docs/BENCHMARKS.md)."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from app.cli import main
from bench import planner_heldout

SUMMARY_KEYS = {
    "tick_ms_p50", "tick_ms_p95", "fallback_rate", "guarded_ticks", "guarded_tick_ms_p50", "guarded_stage_ms_p50",
    "refusals", "meets_tick_p50_target",
}


@pytest.fixture(scope="module")
def report() -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "planner", "--planner", "distilled", "--repeats", "2", "--humans", "4",
                     "--heldout-seeds", "1", "--heldout-time", "0.5", "--json"]) == 0
    return json.loads(out.getvalue())


def test_the_standard_scene_section_keeps_its_figures_and_its_honest_target(report: dict) -> None:
    assert report["planner"] == "distilled" and report["repeats"] == 2 and report["humans"] == 4
    for key in ("fallback_rate", "guarded_tick_ms_p50", "policy_speedup_vs_peek_search", "meets_tick_p50_target",
                "guard_only_fallback_rate", "target_tick_ms_p50"):
        assert key in report, key
    assert 0.0 <= report["fallback_rate"] <= 1.0
    # The target is the whole tick's p50, fallbacks included.
    assert report["meets_tick_p50_target"] == (report["tick_ms_p50"] <= report["target_tick_ms_p50"])


def test_the_heldout_section_replays_every_recorded_tick_to_each_planner(report: dict) -> None:
    held = report["heldout"]
    assert held["scenarios"] == list(planner_heldout.HELDOUT_SCENARIOS)
    assert held["seeds"] == [planner_heldout.HELDOUT_FIRST_SEED] and held["episode_time_s"] == 0.5
    assert held["episodes"] == len(planner_heldout.HELDOUT_SCENARIOS)
    assert held["observations"] == 5 * held["episodes"]  # 0.5 s at the 0.1 s control period
    for arm in ("distilled", "guard_only"):
        summary = held[arm]
        assert set(summary) == SUMMARY_KEYS, arm
        refused = sum(summary["refusals"].values())
        assert refused + summary["guarded_ticks"] == held["observations"], arm
        assert summary["fallback_rate"] == pytest.approx(refused / held["observations"], abs=1e-4)
        assert summary["meets_tick_p50_target"] == (summary["tick_ms_p50"] <= held["target_tick_ms_p50"])
        assert set(summary["guarded_stage_ms_p50"]) == {"policy_ms", "context_ms", "psi_ms", "critics_ms"}
    assert held["meets_tick_p50_target"] == held["distilled"]["meets_tick_p50_target"]
    for key in ("peek_tick_ms_p50", "peek_tick_ms_p95", "policy_ms_p50", "peek_search_ms_p50",
                "policy_speedup_vs_peek_search"):
        assert held[key] is not None, key


def test_the_heldout_sizes_belong_to_the_distilled_planner(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "planner", "--repeats", "1", "--heldout-seeds", "1"]) == 2
    assert "--heldout-seeds" in capsys.readouterr().err
    assert main(["bench", "planner", "--planner", "distilled", "--repeats", "1", "--heldout-time", "0"]) == 2
