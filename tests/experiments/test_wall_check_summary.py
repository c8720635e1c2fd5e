"""The verdict of the exact wall check against the old code (``summary.R6_WALL_CHECK_RULE``)."""

from __future__ import annotations

from typing import Any

from experiments.sweeps import wall_check_summary as wc


def _row(scene: str, seed: int, *, time_s: float | None = 10.0, walls: int = 0, fault: int = 0,
         limit: float | None = 1.5) -> dict[str, Any]:
    outcome = "success" if time_s is not None else "collision"
    return {"scenario": scene, "planner": "peek", "stack": "shipped", "seed": seed, "human_speed_mps": 1.0,
            "walker_speed_limit_mps": limit, "outcome": outcome, "success": time_s is not None,
            "time_to_goal_s": time_s, "at_fault_contacts": fault, "collisions_wall": walls,
            "at_rest_contacts": 0, "error": ""}


def test_no_wall_contact_agrees_and_the_time_ratio_pairs_cases_both_reached() -> None:
    new = [_row("blind-corner", s, time_s=11.0) for s in range(1200, 1210)]
    old = [_row("blind-corner", s, time_s=None if s == 1203 else 10.0, walls=int(s == 1203)) for s in range(1200, 1210)]
    word, lines = wc.verdict(new, old)
    text = "\n".join(lines)
    assert word == "agrees"
    assert "new check, over 10 episodes: 0 (0 needed): **holds**; old code: 1 over 10" in text
    assert "new / old, pooled: 1.100 [1.100, 1.100] (9 pairs) (a cost of the check)" in text
    table = wc.outcomes_table(new, old).splitlines()
    assert table[2] == "| blind-corner | new check | 10 | 10 | 0 | 0 | 0 | 0 |"
    assert table[3] == "| blind-corner | old code | 10 | 9 | 1 | 0 | 0 | 1 |"


def test_a_wall_contact_of_the_new_check_disagrees_and_rows_without_the_limit_are_left_out() -> None:
    new = [_row("crossing", 1200, walls=1), _row("crossing", 1201, limit=None, fault=1)]
    word, lines = wc.verdict(new, [])
    assert word == "disagrees"
    assert "over 1 episodes: 1 (0 needed): **fails**" in "\n".join(lines)
    assert "(2) at-fault contacts, new check: 0" in "\n".join(lines)
    assert "not measured (no old-code episodes)" in "\n".join(lines)
