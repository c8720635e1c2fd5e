"""The rear figure (issue 17): its grid, a --quick run, and its pre-registered rule on hand-made rows."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import pytest

from experiments.sweeps import rear_summary
from experiments.sweeps.cli import cli_sweep
from experiments.sweeps.figures import FIGURES, REAR_SCENARIOS, REAR_SPEEDS, SweepOptions


def test_full_grid_is_peek_over_rear_models_predictors_walkers_fast_speeds_and_fresh_seeds() -> None:
    configs = FIGURES["rear"].build(SweepOptions())
    assert REAR_SPEEDS == (2.5, 3.0, 3.5) and REAR_SCENARIOS == ("hallway-25", "hallway-50", "hallway-100")
    assert len(configs) == 2 * 3 * 3 * 2 * 2 * 3 == len({c.key for c in configs})
    assert {c.planner for c in configs} == {"peek"}
    assert {(c.predictor, c.rear_model, c.rear_walkers) for c in configs} == {
        (p, m, w) for p in (None, "resmix") for m in ("none", "yield") for w in ("yield", "blind")
    }
    assert min(c.seed for c in configs) >= 1000
    small = FIGURES["rear"].build(SweepOptions(scenarios=("hallway-50",), seeds=1, predictors=("cv",)))
    assert len(small) == 2 * 3 * 2 and {c.arm for c in small} == {"peek+rear-none", "peek+rear-yield"}


@pytest.mark.slow
def test_quick_rear_sweep_runs_both_rear_models_on_both_walker_arms(tmp_path: Path) -> None:
    args = argparse.Namespace(figure="rear", quick=True, seeds=None, out=str(tmp_path), workers=1, cluster=None,
                              max_time=12.0)
    assert cli_sweep(args) == 0
    with (tmp_path / "rear.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert sorted((r["rear_walkers"], r["rear_model"]) for r in rows) == [
        ("blind", "none"), ("blind", "yield"), ("yield", "none"), ("yield", "yield")]
    assert all(r["panic_dodges"] != "" and r["robot_rear_contacts"] != "" for r in rows)
    text = (tmp_path / "rear.md").read_text()
    assert "walkers yield, predictor cv" in text and "walkers blind, predictor cv" in text
    assert "Verdict (every predictor, both walker arms)" in text


def _row(model: str, seed: int, panic: int, time_s: float = 10.0, ps: int = 0, collided: bool = False) -> dict[str, Any]:
    return {"scenario": "hallway-25", "human_speed_mps": 3.0, "seed": seed, "rear_model": model,
            "rear_walkers": "yield", "planner": f"peek+rear-{model}", "success": not collided,
            "time_to_goal_s": None if collided else time_s, "panic_dodges": panic, "dodge_episodes": panic,
            "personal_space_violations": ps, "collisions_human": int(collided), "collisions_wall": 0,
            "outcome": "collision" if collided else "success", "rear_contacts": 0, "robot_rear_contacts": 0}


def test_the_rule_needs_an_80_percent_cut_and_nothing_worse() -> None:
    none = [_row("none", s, 2, 10.0) for s in range(5)]
    good = [_row("yield", s, 1 if s == 0 else 0, 10.0) for s in range(5)]  # 10 -> 1: 90 % fewer
    assert set(rear_summary.judge(none + good).values()) == {True}
    weak = [_row("yield", s, 1 if s < 3 else 0, 10.0) for s in range(5)]  # 10 -> 3: 70 %
    assert rear_summary.judge(none + weak)["panic reduced >= 80 %"] is False
    slow = [_row("yield", s, 0, 12.0 + 0.1 * s) for s in range(5)]
    assert rear_summary.judge(none + slow)["time to goal not worse"] is False
    crowded = [_row("yield", s, 0, 10.0, ps=1 if s == 0 else 0) for s in range(5)]
    checks = rear_summary.judge(none + crowded)
    assert checks["PS entries not more"] is False and checks["panic reduced >= 80 %"] is True
    crash = [_row("yield", s, 0, 10.0, collided=s == 0) for s in range(5)]
    assert rear_summary.judge(none + crash)["collisions not more"] is False
    no_panic = [_row("none", s, 0) for s in range(5)]
    assert rear_summary.judge(no_panic + good)["panic reduced >= 80 %"] is None
