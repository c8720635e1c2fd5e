"""The occlusion figure (R6): its grid, its bootstrap intervals and its rule, on hand-made rows."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from experiments.sweeps import summary
from experiments.sweeps.cli import sweep
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.figures import (
    EVAL_SEED_START,
    FIGURES,
    OCCLUSION_PLANNERS,
    OCCLUSION_SCENARIOS,
    SweepOptions,
)
from experiments.sweeps.stats import bootstrap_mean, bootstrap_ratio
from sim.layouts import LAYOUTS


def test_full_grid_is_four_scenes_seven_planners_three_speeds_ten_fresh_seeds() -> None:
    configs = FIGURES["occlusion"].build(SweepOptions())
    assert set(OCCLUSION_SCENARIOS) == set(LAYOUTS)
    assert OCCLUSION_PLANNERS == ("peek", "nopeek", "blind", "cadrl", "psmm", "hateb", "distilled")
    assert len(configs) == 4 * 7 * 3 * 10 == len({c.key for c in configs})
    assert sorted({c.seed for c in configs}) == list(range(EVAL_SEED_START, EVAL_SEED_START + 10))
    assert min(c.seed for c in configs) >= 1000
    quick = FIGURES["occlusion"].build(SweepOptions(quick=True))
    assert len(quick) == 4 * 7 and {c.seed for c in quick} == {1000}
    assert {c.seed for c in FIGURES["occlusion"].build(SweepOptions(seeds=3))} == {1000, 1001, 1002}


def test_bootstrap_intervals_are_seeded_and_bracket_the_mean() -> None:
    values = [0.0, 1.0, 3.0, 0.0, 2.0, 5.0, 1.0]
    a, b = bootstrap_mean(values), bootstrap_mean(values)
    assert a == b and a.n == 7 and a.value == pytest.approx(12 / 7)
    assert a.lo <= a.value <= a.hi and a.lo < a.hi
    zeros = bootstrap_mean([0, 0, 0, 0])
    assert (zeros.value, zeros.lo, zeros.hi) == (0.0, 0.0, 0.0)
    one = bootstrap_mean([2.0, None, "x", math.nan])
    assert one.n == 1 and one.value == 2.0 and math.isnan(one.lo)
    ratio = bootstrap_ratio([1, 0, 1, 0], [2, 2, 2, 2])
    assert ratio.value == pytest.approx(0.25) and ratio.lo <= 0.25 <= ratio.hi
    paired = bootstrap_ratio([10.0, 20.0, math.nan], [10.0, 10.0, 5.0], paired=True)
    assert paired.n == 2 and paired.value == pytest.approx(1.5)


def _row(planner: str, seed: int, *, harm: tuple[int, int, int] | None = (0, 0, 0), time_s: float = 10.0,
         scenario: str = "occluded-oncoming", success: bool = True) -> dict[str, Any]:
    row: dict[str, Any] = {"scenario": scenario, "planner": planner, "seed": seed, "human_speed_mps": 0.5,
                           "success": success, "time_to_goal_s": time_s if success else None,
                           "collisions_human": 0, "collisions_wall": 0}
    if harm is not None:
        row.update(hidden_collisions=harm[0], hidden_ps_entries=harm[1], late_detections=harm[2],
                   blind_overspeed=0.5 * sum(harm))
    return row


def _arms(peek_harm: int, blind_harm: int, peek_s: float, blind_s: float, nopeek_s: float,
          recorded: bool = True) -> list[dict[str, Any]]:
    rows = []
    for seed in range(1000, 1006):
        rows.append(_row("peek", seed, harm=(0, peek_harm, 0) if recorded else None, time_s=peek_s + 0.1 * (seed % 3)))
        rows.append(_row("blind", seed, harm=(1, blind_harm - 1, 0) if recorded else None,
                         time_s=blind_s + 0.1 * (seed % 3)))
        rows.append(_row("nopeek", seed, harm=(0, 0, 0) if recorded else None, time_s=nopeek_s + 0.1 * (seed % 3)))
    return rows


def test_rule_agrees_when_peek_halves_hidden_harm_near_blinds_time_and_beats_nopeek() -> None:
    word, lines = summary.occlusion_verdict(_arms(peek_harm=1, blind_harm=3, peek_s=11.0, blind_s=10.0, nopeek_s=14.0))
    assert word == "agrees" and all("**holds**" in line for line in lines) and len(lines) == 3


@pytest.mark.parametrize(
    "arms, failing",
    [
        (dict(peek_harm=2, blind_harm=3, peek_s=10.0, blind_s=10.0, nopeek_s=14.0), "(1)"),  # 2/3 > half
        (dict(peek_harm=1, blind_harm=3, peek_s=11.6, blind_s=10.0, nopeek_s=14.0), "(2)"),  # 16 % slower
        (dict(peek_harm=1, blind_harm=3, peek_s=11.0, blind_s=10.0, nopeek_s=11.0), "(3)"),  # not faster
    ],
)
def test_rule_disagrees_when_any_part_fails(arms: dict[str, Any], failing: str) -> None:
    word, lines = summary.occlusion_verdict(_arms(**arms))
    assert word == "disagrees"
    assert [line.startswith(f"- {failing}") for line in lines if "**fails**" in line] == [True]


def test_rule_is_not_measured_without_the_leap_blind_metrics_or_when_blind_never_came_to_harm() -> None:
    word, lines = summary.occlusion_verdict(_arms(1, 3, 11.0, 10.0, 14.0, recorded=False))
    assert word == "not measured" and "not in these episodes" in lines[0]
    harmless = [{**r, "hidden_collisions": 0, "hidden_ps_entries": 0} for r in _arms(0, 1, 11.0, 10.0, 14.0)]
    word, lines = summary.occlusion_verdict(harmless)
    assert word == "not measured" and "nothing to halve" in lines[0]


def test_summary_shows_leap_blind_columns_only_when_recorded() -> None:
    with_metrics = summary.occlusion(_arms(1, 3, 11.0, 10.0, 14.0))
    header = with_metrics.splitlines()[0]
    for name in ("late_detections", "hidden_collisions", "hidden_ps_entries", "blind_overspeed", "hidden harm"):
        assert name in header
    assert "| all | peek |" in with_metrics and "[" in with_metrics and "Verdict: **agrees**" in with_metrics
    without = summary.occlusion(_arms(1, 3, 11.0, 10.0, 14.0, recorded=False))
    assert "late_detections" not in without.splitlines()[0]
    assert "Not recorded by these episodes: late_detections, late_conflicts, hidden_collisions" in without
    assert "Verdict: **not measured**" in without


def test_the_second_rule_judges_conflict_harm_and_is_shown_beside_the_first() -> None:
    # Blind's harm is all late detections off the path (no conflicts), peek's a real conflict:
    # the first rule agrees (peek 1 vs blind 3), the second disagrees (peek 1 vs blind 1).
    rows = _arms(peek_harm=1, blind_harm=3, peek_s=11.0, blind_s=10.0, nopeek_s=14.0)
    for r in rows:
        r["late_conflicts"] = 0 if r["planner"] != "blind" else 0
        if r["planner"] == "blind":
            r.update(hidden_collisions=0, hidden_ps_entries=1, late_detections=2)
    assert summary.occlusion_verdict(rows)[0] == "agrees"
    word, lines = summary.occlusion_verdict(rows, summary.conflict_harm, "conflict harm")
    assert word == "disagrees" and lines[0].startswith("- (1) conflict harm") and "**fails**" in lines[0]
    text = summary.occlusion(rows)
    assert "Verdict: **agrees**" in text and "Verdict by the second rule: **disagrees**" in text
    assert "conflict harm" in text.splitlines()[0]


def test_every_figure_starts_at_the_evaluation_seeds_unless_told_otherwise() -> None:
    for name, figure in FIGURES.items():
        if name == "laned":
            continue  # needs the peek weights the CLI fills in; same seed_range
        seeds = {c.seed for c in figure.build(SweepOptions(quick=True))}
        assert min(seeds) == EVAL_SEED_START, name
        tuning = {c.seed for c in figure.build(SweepOptions(quick=True, first_seed=7))}
        assert tuning == {7}, name


def test_a_walker_speed_limit_is_part_of_the_key_only_when_set_and_reaches_the_episode(tmp_path: Path) -> None:
    plain = EpisodeConfig("crossing", "peek", 1000)
    limited = EpisodeConfig("crossing", "peek", 1000, walker_speed_limit_mps=1.5)
    assert "walker_speed_limit_mps" not in plain.to_dict() and limited.to_dict()["walker_speed_limit_mps"] == 1.5
    assert plain.key != limited.key and EpisodeConfig.from_dict(limited.to_dict()) == limited
    opts = SweepOptions(quick=True, scenarios=("crossing",), speeds=(1.5,), seeds=1, max_time_s=2.0,
                        walker_speed_limit_mps=1.5)
    out = sweep("occlusion", opts, tmp_path, progress=False)
    assert out.csv.name == "occlusion-limit1.5.csv"
    assert not out.report.failed
    rows = [o.metrics for o in out.report.outcomes]
    assert rows and all(m["walker_speed_limit_mps"] == 1.5 for m in rows)
    assert any("Walker speed limit: every simulated person at most 1.5 m/s" in n for n in out.notes)
