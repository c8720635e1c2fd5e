"""Tuning-seed checks behind docs/RESULTS.md, R6 ("Two changes tried on tuning seeds").

``python -m experiments.r6_checks c3`` compares peek at c3 = 200 and 1000 with
blind in ``crossing`` and ``doorways`` (seeds 0-4, walkers at 1.0 m/s, the
planner seeded with the episode seed); ``python -m experiments.r6_checks
failsafe`` compares peek with and without the fail-safe (which replaced the
braking check of R6) in
``blind-corner`` (seeds 0-9, walkers at 1.0 and 1.5 m/s, default planner
seed). Tuning seeds only (below 1000): these choose the next change, they are
not evidence.
"""

from __future__ import annotations

import statistics
import sys
from typing import Any

from experiments.episode import run_episode
from planner.registry import make_planner

_HIDDEN = ("hidden_collisions", "hidden_ps_entries")


def _harm(m: dict[str, Any], late: str) -> float:
    return sum(float(m[k]) for k in (*_HIDDEN, late))


def c3_check() -> None:
    """Hidden harm, conflict harm and time to goal per arm and scene."""
    arms: tuple[tuple[str, str, dict[str, float]], ...] = (
        ("peek c3=200", "peek", {}), ("peek c3=1000", "peek", {"c3": 1000.0}), ("blind", "blind", {}),
    )
    for scenario in ("crossing", "doorways"):
        for label, name, over in arms:
            rows = [run_episode(scenario, make_planner(name, seed=s, **over), seed=s, human_speed=1.0).metrics
                    for s in range(5)]
            times = [float(m["time_to_goal_s"]) for m in rows if m["time_to_goal_s"] is not None]
            print(f"{scenario} {label}: hidden harm {statistics.mean(_harm(m, 'late_detections') for m in rows):.2f}"
                  f" conflict harm {statistics.mean(_harm(m, 'late_conflicts') for m in rows):.2f}"
                  f" time {statistics.mean(times) if times else float('nan'):.2f} s"
                  f" successes {sum(m['outcome'] == 'success' for m in rows)}/5", flush=True)


def failsafe_check() -> None:
    """Wall and human contacts and successes of peek with and without the fail-safe (``failsafe``,
    which replaced the braking check)."""
    for speed in (1.0, 1.5):
        for check in (0, 1):
            rows = [run_episode("blind-corner", make_planner("peek", failsafe=check), seed=s,
                                human_speed=speed).metrics for s in range(10)]
            print(f"{speed} m/s failsafe={check}: wall {sum(int(m['collisions_wall']) for m in rows)}"
                  f" human {sum(int(m['collisions_human']) for m in rows)}"
                  f" successes {sum(m['outcome'] == 'success' for m in rows)}/10"
                  f" times {[m['time_to_goal_s'] for m in rows]}", flush=True)


if __name__ == "__main__":
    {"c3": c3_check, "failsafe": failsafe_check}[sys.argv[1] if len(sys.argv) > 1 else "c3"]()
