"""Estimate how long a full figure sweep takes from a measured subset of its episodes.

The full ``length`` sweep of Sharma & How's R2 (3 lengths x 15 walker speeds x
4 planners x 5 seeds = 900 episodes) is too long to run on a shared machine
just to time it. Instead a representative subset is run and this module
extrapolates: the mean wall time per episode of each (hallway, planner) cell
measured, times the number of full-grid episodes in that cell, summed and
divided by the worker count (assuming near-perfect parallel speed-up, since
episodes are independent). A planner with no measurement is given the mean
of the measured baselines on the same hallway, and the output says so. It is
an estimate, never a measurement.

Usage: ``python -m experiments.sweeps.estimate CSV [CSV ...] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from experiments.sweeps.figures import FIGURES, SweepOptions
from experiments.sweeps.stats import Row, group


@dataclass(frozen=True)
class CellEstimate:
    """One (hallway, planner) cell of the estimate."""

    scenario: str
    planner: str
    episodes: int
    measured: int
    mean_wall_s: float
    stand_in: bool

    @property
    def total_s(self) -> float:
        return self.episodes * self.mean_wall_s


def estimate(rows: Sequence[Row], figure: str = "length") -> list[CellEstimate]:
    """Per-cell estimates of the full (non-quick) sweep of ``figure`` from measured ``rows``."""
    full = FIGURES[figure].build(SweepOptions())
    counts: dict[tuple[str, str], int] = {}
    for c in full:
        counts[(c.scenario, c.planner)] = counts.get((c.scenario, c.planner), 0) + 1
    measured = {
        (str(k[0]), str(k[1])): [float(r["wall_s"]) for r in rs if not r.get("error")]
        for k, rs in group(rows, ["scenario", "planner"]).items()
    }
    cells = []
    for (scenario, planner), n in sorted(counts.items()):
        walls = measured.get((scenario, planner), [])
        stand_in = not walls
        if stand_in:
            walls = [w for (s, p), ws in measured.items() if s == scenario and p != "peek" for w in ws]
        mean = float(np.mean(walls)) if walls else float("nan")
        cells.append(CellEstimate(scenario, planner, n, 0 if stand_in else len(walls), mean, stand_in))
    return cells


def _read(paths: Sequence[str]) -> list[Row]:
    rows: list[Row] = []
    for path in paths:
        with Path(path).open() as handle:
            rows.extend(csv.DictReader(handle))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", nargs="+")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--figure", default="length")
    args = parser.parse_args(argv)
    cells = estimate(_read(args.csv), args.figure)
    print("| hallway | planner | full-grid episodes | measured episodes | mean wall / episode [s] | total [min] |")
    print("|---|---|---|---|---|---|")
    for c in cells:
        note = " (stand-in: other baselines' mean)" if c.stand_in else ""
        print(f"| {c.scenario} | {c.planner} | {c.episodes} | {c.measured}{note} | {c.mean_wall_s:.1f} | "
              f"{c.total_s / 60:.1f} |")
    total = sum(c.total_s for c in cells)
    print(f"\nEstimated serial time {total / 60:.1f} min; with {args.workers} workers "
          f"{total / 60 / args.workers:.1f} min (estimate, assumes linear speed-up).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
