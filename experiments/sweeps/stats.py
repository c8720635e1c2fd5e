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
    """Mean, standard deviation, extremes and count of one group's values (and the values)."""

    mean: float
    std: float
    lo: float
    hi: float
    n: int
    values: tuple[float, ...] = ()

    @staticmethod
    def of(values: Iterable[Any]) -> Spread:
        data = np.array([float(v) for v in values if _finite(v)], dtype=float)
        if data.size == 0:
            return Spread(math.nan, math.nan, math.nan, math.nan, 0)
        return Spread(float(data.mean()), float(data.std()), float(data.min()), float(data.max()), int(data.size),
                      tuple(float(v) for v in data))

    def text(self, digits: int = 2) -> str:
        """``mean [lo, hi] (n)``: the mean with its bootstrap 95 % interval (``bootstrap_mean``), or ``n/a``."""
        if self.n == 0:
            return "n/a"
        return bootstrap_mean(self.values).text(digits)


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


#: Resamples and seed of every bootstrap interval (fixed, so a summary is a pure function of its rows).
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap 95 % interval and the sample count(s) behind it.

    ``lo``/``hi`` are NaN when there are too few samples to resample (n < 2).
    """

    value: float
    lo: float
    hi: float
    n: int

    def text(self, digits: int = 2) -> str:
        """``value [lo, hi] (n)``, or ``n/a`` without samples."""
        if self.n == 0 or not math.isfinite(self.value):
            return "n/a"
        if not (math.isfinite(self.lo) and math.isfinite(self.hi)):
            return f"{self.value:.{digits}f} (n={self.n})"
        return f"{self.value:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}] (n={self.n})"


def _values(values: Iterable[Any]) -> np.ndarray:
    return np.array([float(v) for v in values if _finite(v)], dtype=float)


def bootstrap_mean(values: Iterable[Any], confidence: float = 0.95) -> Interval:
    """Mean of the finite ``values`` with a percentile bootstrap interval (``scipy.stats.bootstrap``).

    Percentile rather than BCa: BCa is undefined for constant samples (all
    zeros is common for collision counts), percentile gives the point there.
    Resamples and seed are ``BOOTSTRAP_RESAMPLES`` / ``BOOTSTRAP_SEED``.
    """
    from scipy import stats

    data = _values(values)
    if data.size == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(data.mean())
    if data.size < 2:
        return Interval(mean, math.nan, math.nan, 1)
    res = stats.bootstrap((data,), np.mean, confidence_level=confidence, n_resamples=BOOTSTRAP_RESAMPLES,
                          method="percentile", random_state=np.random.default_rng(BOOTSTRAP_SEED))
    ci = res.confidence_interval
    return Interval(mean, float(ci.low), float(ci.high), int(data.size))


def bootstrap_ratio(
    numerator: Iterable[Any], denominator: Iterable[Any], confidence: float = 0.95, *, paired: bool = False
) -> Interval:
    """mean(numerator) / mean(denominator), with a percentile bootstrap interval.

    Independent samples are resampled each on its own; with ``paired=True``
    the two sequences are pairs (same length, e.g. the same scenario, speed
    and seed) resampled together (``scipy.stats.bootstrap``'s ``paired``),
    and only pairs with both values finite are kept. ``n`` is the smaller
    sample (the pair count when paired). The value is NaN (and the
    interval too) when the denominator's mean is 0; resamples whose
    denominator mean is 0 count as an infinite ratio, so ``hi`` may be inf.
    """
    from scipy import stats

    if paired:
        pairs = [(x, y) for x, y in zip(numerator, denominator, strict=True) if _finite(x) and _finite(y)]
        a = np.array([float(x) for x, _ in pairs], dtype=float)
        b = np.array([float(y) for _, y in pairs], dtype=float)
    else:
        a, b = _values(numerator), _values(denominator)
    n = int(min(a.size, b.size))
    if n == 0 or float(b.mean()) == 0.0:
        return Interval(math.nan, math.nan, math.nan, n)
    value = float(a.mean()) / float(b.mean())
    if n < 2:
        return Interval(value, math.nan, math.nan, n)

    def ratio(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        den = np.mean(y, axis=axis)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, np.mean(x, axis=axis) / np.where(den > 0, den, 1.0), np.inf)

    with np.errstate(invalid="ignore"):  # resamples whose denominator mean is 0 give inf (an open interval)
        res = stats.bootstrap((a, b), ratio, confidence_level=confidence, n_resamples=BOOTSTRAP_RESAMPLES,
                              method="percentile", paired=paired, random_state=np.random.default_rng(BOOTSTRAP_SEED))
    ci = res.confidence_interval
    return Interval(value, float(ci.low), float(ci.high), n)
