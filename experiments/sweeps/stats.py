"""Small statistics over sweep rows: group by config fields, mean and spread.

Rows are the flat dicts of ``EpisodeOutcome.row()``. Missing and non-finite
values are left out of every statistic rather than counted as zero, and each
summary keeps its sample count so a figure can say how many episodes it rests
on.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways" (means and spreads over
seeds, as in its result figures).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

Row = dict[str, Any]


@dataclass(frozen=True)
class Spread:
    """Mean, standard deviation, extremes and count of one group's values."""

    mean: float
    std: float
    lo: float
    hi: float
    n: int

    @staticmethod
    def of(values: Iterable[Any]) -> Spread:
        data = np.array([float(v) for v in values if _finite(v)], dtype=float)
        if data.size == 0:
            return Spread(math.nan, math.nan, math.nan, math.nan, 0)
        return Spread(float(data.mean()), float(data.std()), float(data.min()), float(data.max()), int(data.size))

    def text(self, digits: int = 2) -> str:
        """``mean ± std (n)`` or ``n/a``."""
        if self.n == 0:
            return "n/a"
        return f"{self.mean:.{digits}f} ± {self.std:.{digits}f} (n={self.n})"


def _finite(value: Any) -> bool:
    if value is None or isinstance(value, str):
        return False
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def ok_rows(rows: Sequence[Row]) -> list[Row]:
    """Rows of episodes that ran (an episode that crashed has no metrics)."""
    return [r for r in rows if not r.get("error")]


def group(rows: Sequence[Row], by: Sequence[str]) -> dict[tuple[Any, ...], list[Row]]:
    """Rows grouped by the values of the ``by`` columns, keys sorted."""
    groups: dict[tuple[Any, ...], list[Row]] = defaultdict(list)
    for row in rows:
        groups[tuple(row.get(name) for name in by)].append(row)
    return dict(sorted(groups.items(), key=lambda item: tuple(_sort_key(v) for v in item[0])))


def _sort_key(value: Any) -> tuple[int, Any]:
    if isinstance(value, int | float):
        return (0, value)
    return (1, str(value))


def spread(rows: Sequence[Row], metric: str) -> Spread:
    """Spread of ``metric`` over ``rows``."""
    return Spread.of(r.get(metric) for r in rows)


def fraction(rows: Sequence[Row], metric: str) -> float:
    """Share of rows whose ``metric`` is truthy (NaN for no rows)."""
    if not rows:
        return math.nan
    return sum(1 for r in rows if _truthy(r.get(metric))) / len(rows)


def _truthy(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in {"1", "true", "yes"}
    return bool(value)


def time_to_goal(row: Row) -> float:
    """Time to goal [s] of a successful episode, NaN otherwise (a failed run has no time)."""
    if not _truthy(row.get("success")):
        return math.nan
    value = row.get("time_to_goal_s")
    return float(value) if value is not None and _finite(value) else math.nan


def collided(row: Row) -> bool:
    """The episode ended in contact with a human or a wall.

    An episode whose outcome is ``"collision"`` counts too: highway-env ends an
    episode when its box bodies overlap, which the circle-based contact counts
    of the metrics can miss.
    """
    if row.get("outcome") == "collision":
        return True
    return any(_finite(row.get(k)) and float(row[k]) > 0 for k in ("collisions_human", "collisions_wall"))
