"""Does the ranking of planners survive a change of crowd? Kendall's tau between two sets of episodes.

Issue 32 asks where the project's conclusions are artefacts of its own
walkers: the same planners are run among the built-in social-force crowd,
JuPedSim's pedestrians (``--crowd-model jupedsim``) and replayed real people
(``peekpass socnav``), and their rankings compared per measure with Kendall's
tau-b (``scipy.stats.kendalltau``, ties allowed):

- ``success_rate``: successes / episodes;
- ``at_fault_per_episode``: at-fault contacts per episode;
- ``time_median``: the median over successes of the time measure of each set
  (``time_to_goal_s`` in sweeps, ``time_to_goal_ratio`` in socnav).

Tau is computed on the measure's values over the planners both sets have
(a planner without successes has no median time and drops out of that
measure), so its sign says whether the two crowds order the planners alike.

``python -m experiments.crowd_compare A.csv[,A2.csv..] B.csv[,B2.csv..] [--time-a KEY] [--time-b KEY]``
prints one JSON object: per measure, both sets' values, tau, its p-value and
the number of planners compared.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

MEASURES = ("success_rate", "at_fault_per_episode", "time_median")


def _truthy(value: Any) -> bool:
    return str(value).strip().lower() in ("true", "1", "1.0")


def _number(value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return math.nan
    return x


def planner_measures(rows: Sequence[dict[str, Any]], time_key: str = "time_to_goal_s") -> dict[str, dict[str, float]]:
    """Each planner's ``MEASURES`` over its rows (CSV rows: values may be text)."""
    by: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by.setdefault(str(row["planner"]), []).append(row)
    out: dict[str, dict[str, float]] = {}
    for planner, rs in sorted(by.items()):
        wins = [r for r in rs if _truthy(r["success"])]
        times = [t for t in (_number(r.get(time_key)) for r in wins) if math.isfinite(t)]
        faults = [_number(r.get("at_fault_contacts")) for r in rs]
        out[planner] = {
            "episodes": float(len(rs)),
            "success_rate": len(wins) / len(rs),
            "at_fault_per_episode": float(np.nansum(faults)) / len(rs),
            "time_median": float(np.median(times)) if times else math.nan,
        }
    return out


def kendall_by_measure(a: dict[str, dict[str, float]], b: dict[str, dict[str, float]]) -> dict[str, dict[str, Any]]:
    """Kendall's tau-b between the planners' values of each measure in ``a`` and ``b``."""
    from scipy.stats import kendalltau

    out: dict[str, dict[str, Any]] = {}
    for measure in MEASURES:
        names = [p for p in sorted(set(a) & set(b))
                 if math.isfinite(a[p][measure]) and math.isfinite(b[p][measure])]
        xs = [a[p][measure] for p in names]
        ys = [b[p][measure] for p in names]
        tau = p_value = math.nan
        if len(names) >= 2 and len(set(xs)) > 1 and len(set(ys)) > 1:
            result = kendalltau(xs, ys)
            tau, p_value = float(result.statistic), float(result.pvalue)
        out[measure] = {"planners": names, "a": dict(zip(names, xs, strict=True)), "b": dict(zip(names, ys, strict=True)),
                        "tau": None if math.isnan(tau) else round(tau, 3),
                        "p_value": None if math.isnan(p_value) else round(p_value, 3), "n": len(names)}
    return out


def read_rows(paths: str) -> list[dict[str, Any]]:
    """The rows of comma-separated CSV files."""
    rows: list[dict[str, Any]] = []
    for path in (p for p in paths.split(",") if p):
        with open(path, newline="") as handle:
            rows.extend(csv.DictReader(handle))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.crowd_compare", description=__doc__.split("\n")[0])
    parser.add_argument("a", help="CSV file(s) of the first crowd, comma-separated")
    parser.add_argument("b", help="CSV file(s) of the second crowd, comma-separated")
    parser.add_argument("--time-a", default="time_to_goal_s", help="time column of the first (default time_to_goal_s)")
    parser.add_argument("--time-b", default="time_to_goal_s", help="time column of the second")
    args = parser.parse_args(argv)
    a = planner_measures(read_rows(args.a), args.time_a)
    b = planner_measures(read_rows(args.b), args.time_b)
    print(json.dumps(kendall_by_measure(a, b), sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
