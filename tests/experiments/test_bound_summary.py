"""The report of the hidden-speed bound sweep (experiments.sweeps.bound_summary), on hand-made rows."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from experiments.sweeps import bound_summary


def _row(planner: str, stack: str, seed: int, speed: float, time_s: float | None, bound: float | None = None,
         scene: str = "doorways", **metrics: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"scenario": scene, "planner": planner, "stack": stack, "seed": seed,
                           "human_speed_mps": speed, "success": time_s is not None, "time_to_goal_s": time_s,
                           "outcome": "success" if time_s is not None else metrics.pop("outcome", "stuck"),
                           "walker_speed_limit_mps": 1.5, **metrics}
    if bound is not None:
        row["hidden_speed_bound_mps"] = bound
    return row


def _rows() -> list[dict[str, Any]]:
    raw = [_row("blind", "raw", s, v, 10.0, scene=sc) for sc in ("doorways", "crossing") for s in (1300, 1301)
           for v in (0.5, 1.5)]
    low = [_row("peek", "shipped", s, v, 12.0, 1.0, scene=sc) for sc in ("doorways", "crossing")
           for s in (1300, 1301) for v in (0.5, 1.5)]
    low[3] = _row("peek", "shipped", 1301, 1.5, None, 1.0, outcome="collision", at_fault_contacts=1)
    # No bound recorded: the default, 1.5 m/s.
    default = [_row("peek", "shipped", s, v, 20.0 if sc == "doorways" else 15.0, scene=sc)
               for sc in ("doorways", "crossing") for s in (1300, 1301) for v in (0.5, 1.5)]
    default[0]["collisions_wall"] = 1
    return raw + low + default


def test_each_bound_gets_its_outcomes_its_contacts_split_by_walker_speed_and_its_paired_price() -> None:
    low, default = bound_summary.bound_lines(_rows())
    assert (low.bound_mps, default.bound_mps) == (1.0, 1.5)
    assert low.cases == default.cases == 8
    assert low.outcomes == (7, 1, 0) and default.outcomes == (8, 0, 0)
    # The contact was with a 1.5 m/s walker: faster than a 1.0 bound.
    assert (low.fault_within, low.fault_over) == (0, 1)
    assert (default.walls, low.walls) == (1, 0)
    assert low.price.value == pytest.approx(1.2) and low.price.n == 7  # the collision has no time
    assert default.price.value == pytest.approx(1.75) and default.price.n == 8
    assert default.scenes["doorways"].value == pytest.approx(2.0)
    assert default.scenes["crossing"].value == pytest.approx(1.5)


def test_the_report_states_the_rule_and_the_figure_is_written(tmp_path: Path) -> None:
    lines = bound_summary.bound_lines(_rows())
    text = bound_summary.render(lines)
    assert text.startswith("Rule (fixed before the runs): what each hidden-speed bound costs")
    assert "| 1 | 8 | 7 | 1 | 0 | 0 | 1 | 0 | 1.200" in text
    out = tmp_path / "bound.png"
    bound_summary.plot(lines, out)
    assert out.stat().st_size > 10_000
