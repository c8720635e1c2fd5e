"""The emergence figure (issue 30): its grid, its rule on hand-made rows, and its --quick run end to end."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from experiments.errors import UsageError
from experiments.sweeps import emergence_summary, measures
from experiments.sweeps.cli import sweep
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.figures import (
    EMERGENCE_HOLDS,
    EMERGENCE_PLANNERS,
    EMERGENCE_SCENARIOS,
    EMERGENCE_SPEEDS,
    FIGURES,
    SweepOptions,
)
from sim.emergence import EMERGENCE_SCENES

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_the_full_grid_sweeps_holds_speeds_and_the_three_arms() -> None:
    configs = FIGURES["emergence"].build(SweepOptions())
    assert set(EMERGENCE_SCENARIOS) == set(EMERGENCE_SCENES)
    assert EMERGENCE_PLANNERS == ("peek", "nopeek", "blind")
    assert len(EMERGENCE_HOLDS) >= 25 and EMERGENCE_HOLDS[0] == 0.5 and EMERGENCE_HOLDS[-1] == 8.0
    assert EMERGENCE_SPEEDS == (0.75, 1.5, 1.95)
    assert len(configs) == 4 * 3 * 3 * len(EMERGENCE_HOLDS) * 2 == len({c.key for c in configs})
    assert {c.hold_m for c in configs} == set(EMERGENCE_HOLDS) and min(c.seed for c in configs) == 1000
    quick = FIGURES["emergence"].build(SweepOptions(quick=True))
    assert len(quick) == 2 * 3 * 1 * 2 and {c.seed for c in quick} == {1000}


def test_hold_distances_can_be_chosen_for_the_emergence_figure_only(tmp_path: Path) -> None:
    configs = FIGURES["emergence"].build(SweepOptions(holds=(1.0, 2.5), seeds=1, scenarios=("emerge-door",)))
    assert sorted({c.hold_m for c in configs}) == [1.0, 2.5] and len(configs) == 3 * 3 * 2
    with pytest.raises(UsageError, match="emergence"):
        sweep("speed", SweepOptions(quick=True, holds=(1.0,)), tmp_path, progress=False)


def test_a_hold_distance_is_part_of_the_key_only_when_set() -> None:
    plain = EpisodeConfig("emerge-door", "peek", 1000)
    held = EpisodeConfig("emerge-door", "peek", 1000, hold_m=2.5)
    assert "hold_m" not in plain.to_dict() and held.to_dict()["hold_m"] == 2.5
    assert plain.key != held.key and EpisodeConfig.from_dict(held.to_dict()) == held


def _row(planner: str, *, fault: int = 0, walls: int = 0, speed: float = 1.5, stack: str | None = None,
         outcome: str = "success", hold: float = 2.0) -> dict[str, Any]:
    row: dict[str, Any] = {"scenario": "emerge-door", "planner": planner, "seed": 1000, "human_speed_mps": speed,
                           "hold_m": hold, "outcome": outcome, "success": outcome == "success",
                           "time_to_goal_s": 10.0 if outcome == "success" else None, "at_fault_contacts": fault,
                           "at_rest_contacts": 0, "other_moving_contacts": 0, "collisions_human": fault,
                           "collisions_wall": walls, "exposure_s": 0.5, "released_walkers": 1, "released_hidden": 1}
    if stack is not None:
        row["stack"] = stack
    return row


def test_the_rule_agrees_only_with_a_clean_shipped_peek_and_scenes_that_bite() -> None:
    bite = _row("blind", fault=1, outcome="collision")
    word, lines = emergence_summary.emergence_verdict([_row("peek", stack="shipped"), bite])
    assert word == "agrees" and len(lines) == 3 and all("**holds**" in line for line in lines)
    # Faster walkers stay out of the verdict.
    faster = _row("peek", stack="shipped", fault=1, speed=1.95, outcome="collision")
    assert emergence_summary.emergence_verdict([_row("peek", stack="shipped"), faster, bite])[0] == "agrees"
    # An at-fault contact or a wall contact of peek as shipped within the bound fails it.
    assert emergence_summary.emergence_verdict([_row("peek", stack="shipped", fault=1), bite])[0] == "disagrees"
    assert emergence_summary.emergence_verdict([_row("peek", stack="shipped", walls=1), bite])[0] == "disagrees"
    # Rows without a stack ran the planner alone: no shipped peek, nothing to judge.
    word, lines = emergence_summary.emergence_verdict([_row("peek"), bite])
    assert word == "not measured" and "not measured" in lines[0]
    # Scenes that catch nobody prove nothing.
    assert emergence_summary.emergence_verdict([_row("peek", stack="shipped"), _row("blind")])[0] == "not measured"


def test_outcomes_are_three_way() -> None:
    assert [measures.three_way(_row("peek", outcome=o)) for o in ("success", "collision", "stuck", "timeout")] == [
        "success", "collision", "stuck-or-timeout", "stuck-or-timeout"]


def test_the_table_reports_faster_walkers_apart() -> None:
    rows = [_row("peek", fault=1, speed=1.95, outcome="collision", hold=3.0), _row("peek"),
            _row("blind", fault=1, outcome="collision", hold=4.5)]
    text = emergence_summary.emergence_tables(rows)
    lines = [line for line in text.splitlines() if line.startswith("| emerge-door |")]
    assert [line.split(" | ")[1:3] for line in lines] == [["peek (raw)", "<= 1.5"], ["peek (raw)", "> 1.5"],
                                                          ["blind (raw)", "<= 1.5"]]
    assert "| 1 / 0 / 0 |" in lines[0] and "| 0 / 1 / 0 |" in lines[1] and lines[2].endswith("| 4.5 |")
    assert "Verdict: **not measured**" in text


@pytest.mark.slow
def test_the_quick_sweep_writes_csv_png_and_summary(tmp_path: Path) -> None:
    out = tmp_path / "results"
    assert main(["sweep", "--figure", "emergence", "--quick", "--scenarios", "emerge-door", "--out", str(out)]) == 0
    with (out / "emergence.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * 2
    assert {r["planner"] for r in rows} == {"peek", "nopeek", "blind"} and {r["hold_m"] for r in rows} == {"2.0", "5.0"}
    for row in rows:
        assert row["error"] == "" and row["outcome"] in ("success", "collision", "stuck", "timeout")
        assert row["at_fault_contacts"] != "" and row["at_rest_contacts"] != "" and float(row["exposure_s"]) >= 0
        assert row["released_walkers"] == "1"
    assert (out / "emergence.png").read_bytes().startswith(PNG_MAGIC)
    text = (out / "emergence.md").read_text()
    assert f"Episodes: {len(rows)} ran" in text and emergence_summary.EMERGENCE_RULE in text and "Verdict: **" in text
