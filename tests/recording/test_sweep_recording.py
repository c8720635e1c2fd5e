"""``peekpass sweep --record failures|all``: chosen sweep episodes re-run, recorded, and checked to reproduce."""

from __future__ import annotations

from pathlib import Path

from experiments.recorded import chosen, record_outcome
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import EpisodeOutcome, SweepReport, run_one
from recording.reader import read_recording


def outcome(seed: int, max_time_s: float) -> EpisodeOutcome:
    config = EpisodeConfig("hallway-25", "blind", seed, max_time_s=max_time_s)
    return EpisodeOutcome.from_json(run_one(config.to_dict()))


def test_failures_are_the_episodes_that_ran_without_success() -> None:
    timed_out = outcome(1, 0.5)  # 0.5 s cannot reach the far end: a timeout
    assert timed_out.ok and timed_out.metrics["success"] is False
    good = EpisodeOutcome(timed_out.config, {**timed_out.metrics, "success": True})
    crashed = EpisodeOutcome(timed_out.config, {}, error="ValueError: x")
    report = SweepReport([timed_out, good, crashed], reused=0, ran=3)
    assert chosen(report, "failures") == [timed_out]
    assert chosen(report, "all") == [timed_out, good]


def test_a_recorded_rerun_reproduces_the_sweep_episode(tmp_path: Path) -> None:
    o = outcome(2, 0.8)
    path, note = record_outcome(o, tmp_path)
    assert note == "" and path == tmp_path / f"{o.config.key}.mcap"
    rec = read_recording(path)
    assert rec.ticks == o.metrics["ticks"] == 8 and rec.metadata["seed"] == "2"
    altered = EpisodeOutcome(o.config, {**o.metrics, "ticks": 9})
    assert "did not reproduce" in record_outcome(altered, tmp_path)[1]


def test_a_recorded_rerun_uses_the_episodes_predictor(tmp_path: Path) -> None:
    config = EpisodeConfig("hallway-25", "peek", 2, max_time_s=0.3, predictor="resmix")
    o = EpisodeOutcome.from_json(run_one(config.to_dict()))
    assert o.metrics["predictor_used"] == "resmix"
    path, note = record_outcome(o, tmp_path)
    assert note == ""
    assert read_recording(path).metadata["predictor"] == "resmix"  # not the planner's default (cv)
