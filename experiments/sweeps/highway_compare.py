"""Planners side by side in highway-env's laned configuration: collisions, early collisions, speed.

Runs every planner on the same seeds of the default ``HighwayLanedConfig``
(through ``run_sweep``, so episodes are stored and a re-run reuses them) and
prints one markdown row per planner. A collision is counted by
``experiments.sweeps.stats.collided`` for every planner alike; the average speed
of a collided episode is its speed up to the crash and is kept in the mean.
Issue 22's check (peek collides in no more episodes than PSMM and in none
within the first 3 s) is the default use::

    python -m experiments.sweeps.highway_compare --planners peek,psmm --seeds 1000-1019 \\
        --max-time 40 --out results/issue22-eval --workers 2
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.stats import Row, collided, fraction, spread

#: A collision this early counts as "within the first seconds" [s].
EARLY_S = 3.0


def parse_seeds(text: str) -> list[int]:
    """``"1000-1019"`` or ``"1,2,5"`` (or both, comma-separated) as a list of seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        seeds.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return seeds


def early_collision(row: Row, early_s: float = EARLY_S) -> bool:
    """The episode collided and ended within ``early_s`` of its start."""
    return collided(row) and float(row.get("elapsed_s") or 0.0) <= early_s + 1e-9


def table(rows: Sequence[Row], planners: Sequence[str]) -> str:
    """One markdown row per planner: episodes, collisions, early ones, goals, timeouts, speeds."""
    lines = [
        f"| planner | episodes | collisions | within {EARLY_S:g} s | goals | timeouts "
        "| avg speed, all episodes [m/s] | avg speed, goals [m/s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for planner in planners:
        mine = [r for r in rows if r.get("planner") == planner]
        goals = [r for r in mine if fraction([r], "success") == 1.0]
        lines.append(
            f"| {planner} | {len(mine)} | {sum(collided(r) for r in mine)} | "
            f"{sum(early_collision(r) for r in mine)} | {len(goals)} | "
            f"{sum(r.get('outcome') == 'timeout' for r in mine)} | {spread(mine, 'avg_speed').text()} | "
            f"{spread(goals, 'avg_speed').text()} |"
        )
    return "\n".join(lines)


def episodes(rows: Sequence[Row]) -> str:
    """One line per episode: planner, seed, outcome, end time, average speed."""
    ordered = sorted(rows, key=lambda r: (str(r.get("planner")), int(r.get("seed") or 0)))
    return "\n".join(
        f"{r.get('planner')} seed {r.get('seed')}: {r.get('outcome')} at {float(r.get('elapsed_s') or 0):.1f} s, "
        f"avg speed {float(r.get('avg_speed') or 0):.2f} m/s" + (" COLLISION" if collided(r) else "")
        for r in ordered
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.sweeps.highway_compare``: run and print the comparison."""
    parser = argparse.ArgumentParser(prog="python -m experiments.sweeps.highway_compare", description=__doc__.splitlines()[0])
    parser.add_argument("--planners", default="peek,psmm")
    parser.add_argument("--seeds", default="1000-1019", help="e.g. 1000-1019 or 3,7,11")
    parser.add_argument("--max-time", type=float, default=40.0, help="episode time limit [s]")
    parser.add_argument("--out", type=Path, default=Path("results/highway-compare"))
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    configs = [
        EpisodeConfig("laned", planner, seed, max_time_s=args.max_time, env="highway", stack="raw")
        for planner in planners
        for seed in parse_seeds(args.seeds)
    ]
    report = run_sweep(configs, args.out, workers=args.workers, desc="highway-compare")
    for failed in report.failed:
        print(f"episode {failed.config.key} failed: {failed.error}", file=sys.stderr)
    rows = [o.row() for o in report.outcomes if o.ok]
    print(table(rows, planners))
    print()
    print(episodes(rows))
    return 1 if report.failed else 0


if __name__ == "__main__":
    sys.exit(main())
