"""``peekpass bench planner --scaling``: the sweep's structure (axes, sizes, the report), never its timings."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main
from bench import planner_scaling
from planner.config import PlannerParams
from planner.tick_cost import candidate_count


def test_tree_levels_reach_each_asked_candidate_count_within_a_tenth() -> None:
    for target in planner_scaling.CANDIDATES:
        levels = planner_scaling.tree_levels(target)
        count = candidate_count(PlannerParams(**levels))  # valid parameters, counted as the planner builds them
        assert abs(count - target) <= 0.1 * target, (target, levels, count)


def test_the_sweep_times_every_point_of_each_axis_at_the_standard_workload_on_the_others() -> None:
    points = planner_scaling.sweep((128, 256), (0, 3), (64, 128), ticks=1)
    counts = [candidate_count(PlannerParams(**planner_scaling.tree_levels(n))) for n in (128, 256)]
    assert [(p.axis, p.value) for p in points] == [
        ("candidates", counts[0]), ("candidates", counts[1]), ("humans", 0), ("humans", 3), ("psi", 64), ("psi", 128)
    ]
    assert [p.candidates for p in points[:2]] == counts
    assert all(p.candidates == 526 for p in points if p.axis != "candidates")
    assert all(p.humans == planner_scaling.DEFAULT_HUMANS for p in points if p.axis != "humans")
    assert all(p.psi == planner_scaling.DEFAULT_PSI for p in points if p.axis != "psi")
    assert all({"rollouts", "prediction", "psi", "critic:human", "critic:rho", "selection"} <= set(p.stage_cpu_ms_p50)
               for p in points)
    report = planner_scaling.report(points)
    assert set(report["growth_exponent"]) == {"candidates", "humans", "psi"}
    assert report["growth_exponent"]["humans"] is None  # one positive size only: no slope
    assert set(report["stage_growth_exponent"]["psi"]) >= {"critic:rho", "psi"}


def test_the_cli_prints_the_sweep_as_json_and_writes_the_plot(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    real = planner_scaling.sweep
    monkeypatch.setattr(planner_scaling, "sweep", lambda ticks: real((128,), (1,), (64,), ticks=ticks))
    figure = tmp_path / "scaling.png"
    assert main(["bench", "planner", "--scaling", "--repeats", "1", "--json", "--plot", str(figure)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["axis"] for p in out["points"]] == ["candidates", "humans", "psi"]
    assert out["ticks_per_point"] == 1 and figure.stat().st_size > 0
    assert main(["bench", "planner", "--scaling", "--planner", "psmm"]) == 2
