"""Kendall's tau between the planner rankings of two crowds (``experiments.crowd_compare``)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from experiments.crowd_compare import kendall_by_measure, main, planner_measures


def _rows(spec: dict[str, list[tuple[bool, float, int]]]) -> list[dict[str, str]]:
    return [{"planner": p, "success": str(ok), "time_to_goal_s": "" if not ok else str(t), "at_fault_contacts": str(f)}
            for p, eps in spec.items() for ok, t, f in eps]


def test_measures_per_planner_are_over_its_episodes_and_its_successes() -> None:
    m = planner_measures(_rows({"peek": [(True, 10.0, 0), (True, 14.0, 0), (False, 0.0, 1)],
                                "blind": [(False, 0.0, 2)]}))
    assert m["peek"]["success_rate"] == pytest.approx(2 / 3)
    assert m["peek"]["time_median"] == pytest.approx(12.0)
    assert m["peek"]["at_fault_per_episode"] == pytest.approx(1 / 3)
    assert m["blind"]["at_fault_per_episode"] == 2.0 and m["blind"]["time_median"] != m["blind"]["time_median"]


def test_tau_is_one_for_the_same_order_and_minus_one_for_the_reverse(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    a = planner_measures(_rows({"p1": [(True, 10.0, 0)], "p2": [(True, 12.0, 0)], "p3": [(True, 15.0, 1)]}))
    same = planner_measures(_rows({"p1": [(True, 20.0, 0)], "p2": [(True, 21.0, 0)], "p3": [(True, 30.0, 1)]}))
    reverse = planner_measures(_rows({"p1": [(True, 30.0, 0)], "p2": [(True, 21.0, 0)], "p3": [(True, 20.0, 1)]}))
    assert kendall_by_measure(a, same)["time_median"]["tau"] == 1.0
    assert kendall_by_measure(a, reverse)["time_median"]["tau"] == -1.0
    # Every planner succeeded in both: no ordering to compare, no tau.
    assert kendall_by_measure(a, same)["success_rate"]["tau"] is None
    paths = []
    for name, rows in (("a.csv", _rows({"p1": [(True, 10.0, 0)], "p2": [(True, 12.0, 0)]})),
                       ("b.csv", _rows({"p1": [(True, 9.0, 0)], "p2": [(True, 11.0, 0)]}))):
        path = tmp_path / name
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        paths.append(str(path))
    assert main(paths) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["time_median"]["tau"] == 1.0 and out["time_median"]["n"] == 2
