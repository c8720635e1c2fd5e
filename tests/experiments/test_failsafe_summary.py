"""The verdict of R6 under the fail-safe (``summary.R6_FAILSAFE_RULE``) from rows of both stacks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from experiments.sweeps import failsafe_summary as fs

SCENES = ("crossing", "doorways")


def _row(scene: str, planner: str, stack: str, seed: int, *, time_s: float | None = 10.0, fault: int = 0,
         walls: int = 0, limit: float | None = 1.5) -> dict[str, Any]:
    outcome = "success" if time_s is not None else "collision"
    return {"scenario": scene, "planner": planner, "stack": stack, "seed": seed, "human_speed_mps": 1.0,
            "walker_speed_limit_mps": limit, "outcome": outcome, "success": time_s is not None,
            "time_to_goal_s": time_s, "at_fault_contacts": fault, "collisions_wall": walls,
            "at_rest_contacts": 0, "error": ""}


def _rows(peek_time: float = 11.0, peek_fault: int = 0) -> list[dict[str, Any]]:
    rows = []
    for scene in SCENES:
        for seed in range(1000, 1010):
            rows.append(_row(scene, "peek", "shipped", seed, time_s=peek_time, fault=peek_fault if seed == 1000 else 0))
            rows.append(_row(scene, "blind", "raw", seed, time_s=None if seed == 1001 else 10.0,
                             fault=1 if seed == 1001 else 0))
            rows.append(_row(scene, "blind", "shipped", seed, time_s=12.0))
    return rows


def test_a_safe_peek_within_the_price_agrees_and_looking_pays_against_blind() -> None:
    word, lines = fs.verdict(_rows(peek_time=11.0))
    assert word == "agrees"
    text = "\n".join(lines)
    assert "(1) at-fault contacts of peek as shipped over 20 episodes: 0" in text
    assert "(3) at-fault contacts of blind raw over 20 episodes: 2" in text
    assert "pooled: 1.100 [1.100, 1.100] (18 pairs)" in text  # the two blind crashes leave their pairs out
    assert "looking pays against blind" in text and "no nopeek shipped episodes" in text
    assert "below 100 for peek as shipped in: crossing, doorways" in text


def test_a_contact_or_a_price_over_the_goal_disagrees_and_rows_without_the_limit_do_not_count() -> None:
    assert fs.verdict(_rows(peek_fault=1))[0] == "disagrees"
    assert fs.verdict(_rows(peek_time=13.0))[0] == "disagrees"  # 1.3 > 1.25
    unlimited = [{**r, "walker_speed_limit_mps": None} for r in _rows(peek_fault=1)]
    assert fs.verdict(unlimited)[0] == "not measured"


def test_the_command_reads_both_csvs(tmp_path: Path, capsys: Any) -> None:
    import csv

    rows = _rows()
    for stack in ("shipped", "raw"):
        with (tmp_path / f"{stack}.csv").open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(r for r in rows if r["stack"] == stack)
    assert fs.main([str(tmp_path / "shipped.csv"), str(tmp_path / "raw.csv")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Verdict: **agrees**.") and "| crossing | peek shipped | 10 | 10 | 0 | 0 | 0 | 0 | 0 |" in out
