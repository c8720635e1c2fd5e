"""Per-episode measures and judging helpers shared by the sweep summaries and plots.

The summaries (``summary``, ``rear_summary``, ``emergence_summary``) and the
figures (``plots``) read the same columns of a row the same way: the
exploration ratio of R1, a "clear gain" of paired differences, the occlusion
table's columns and harm counts (R6), the emergence arms and speed classes.
They live here, below all of them, so that none of them imports another.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from experiments.sweeps.figures import EMERGENCE_BOUND_MPS
from experiments.sweeps.stats import Row, collided, time_to_goal


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    """A markdown table: the header, its rule and one line per row of ``body``."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def exploration_ratio(row: Row) -> float:
    """The row's 1/(c1 c3) (NaN when the weights are not in the config)."""
    try:
        return 1.0 / (float(row["param_c1"]) * float(row["param_c3"]))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return float("nan")


#: A gain must be at least this share of the reference value to count (practical significance).
MIN_RELATIVE_GAIN = 0.05


def clear_gain(diffs: Sequence[float], reference: float) -> bool | None:
    """Whether paired differences show a clear positive gain.

    Clear means: mean difference above ``MIN_RELATIVE_GAIN * |reference|`` and
    above two standard errors of the paired differences. None when fewer than
    two pairs exist (no spread to judge by).
    """
    d = np.array([x for x in diffs if np.isfinite(x)], dtype=float)
    if d.size < 2:
        return None
    mean = float(d.mean())
    se = float(d.std(ddof=1)) / math.sqrt(d.size)
    return mean > MIN_RELATIVE_GAIN * abs(reference) and mean > 2.0 * se


#: The leap-blind metrics of docs/METRICS.md, in the order the tables show them.
LEAP_BLIND_METRICS = ("late_detections", "late_conflicts", "hidden_collisions", "hidden_ps_entries", "blind_overspeed")
#: The counts summed into an episode's "hidden harm" (one leap into unseen space gone wrong each).
HIDDEN_HARM_METRICS = ("hidden_collisions", "hidden_ps_entries", "late_detections")
#: The same with late conflicts (late detections on a conflict course) in place of late detections.
CONFLICT_HARM_METRICS = ("hidden_collisions", "hidden_ps_entries", "late_conflicts")
def hidden_harm(row: Row, names: Sequence[str] = HIDDEN_HARM_METRICS) -> float:
    """Hidden collisions + hidden personal-space entries + late detections of one episode (NaN if any is missing).

    ``names``: the counts summed (``CONFLICT_HARM_METRICS`` for conflict harm).
    """
    total = 0.0
    for name in names:
        value = row.get(name)
        if value is None or isinstance(value, str) or not math.isfinite(float(value)):
            return math.nan
        total += float(value)
    return total


def conflict_harm(row: Row) -> float:
    """Hidden collisions + hidden personal-space entries + late conflicts of one episode (NaN if any is missing)."""
    return hidden_harm(row, CONFLICT_HARM_METRICS)


def _collisions(row: Row) -> float:
    return float(row.get("collisions_human") or 0) + float(row.get("collisions_wall") or 0)


def recorded(rows: Sequence[Row], name: str) -> bool:
    """Whether some row records ``name`` as a number."""
    return any(r.get(name) is not None and not isinstance(r.get(name), str) for r in rows)


def _metric(name: str) -> Callable[[Row], float]:
    def value(row: Row) -> float:
        v = row.get(name)
        return float(v) if v is not None and not isinstance(v, str) else math.nan

    return value


def occlusion_columns(rows: Sequence[Row]) -> list[tuple[str, Callable[[Row], float]]]:
    """(header, value per episode) of the R6 table; leap-blind metrics only when the rows record them."""
    cols: list[tuple[str, Callable[[Row], float]]] = [
        ("success", lambda r: 1.0 if bool(r.get("success")) else 0.0),
        ("collisions", _collisions),
    ]
    for name in LEAP_BLIND_METRICS:
        if recorded(rows, name):
            cols.append((name, _metric(name)))
    if all(recorded(rows, n) for n in HIDDEN_HARM_METRICS):
        cols.append(("hidden harm", hidden_harm))
    if all(recorded(rows, n) for n in CONFLICT_HARM_METRICS):
        cols.append(("conflict harm", conflict_harm))
    cols.append(("time to goal [s]", time_to_goal))
    return cols


def emergence_stack(row: Row) -> str:
    """``"shipped"`` or ``"raw"``: the row's ``stack`` (rows from before it was recorded ran the planner alone)."""
    value = row.get("stack")
    return str(value) if value else "raw"


def within_bound(row: Row, bound_mps: float = EMERGENCE_BOUND_MPS) -> bool:
    """Whether the row's walker speed is at most the bound (no override: the scenes' default, the bound)."""
    speed = row.get("human_speed_mps")
    return speed is None or float(speed) <= bound_mps + 1e-9


def three_way(row: Row) -> str:
    """The outcome in the three-way form: ``success``, ``collision`` or ``stuck-or-timeout``."""
    outcome = row.get("outcome")
    if outcome == "success" or (outcome is None and bool(row.get("success"))):
        return "success"
    if outcome == "collision" or (outcome is None and collided(row)):
        return "collision"
    return "stuck-or-timeout"


def total(rows: Sequence[Row], name: str) -> float:
    """The sum of ``name`` over the rows (missing or empty: 0)."""
    return float(sum(float(r.get(name) or 0) for r in rows))
