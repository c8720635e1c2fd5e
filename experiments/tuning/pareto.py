"""The speed-safety trade-off of a tuning job: scored episodes, one point per setting, the Pareto front.

An operator tuning the risk parameters (alpha_peek, eps_peek, c1, c3) of the
peek-and-pass planner of Sharma & How ("Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways") trades
progress against the people around the robot. Each parameter setting becomes
one point: its mean progress measure (time to goal or average speed) and its
mean safety measure over the seeds and walker speeds it ran, with their
spread. A point is on the front when no other point is at least as good in
both measures and better in one (ties: identical points are all on it).

Failed episodes (collision or time limit) must not make a setting look good:

- time to goal counts the scenario's time limit;
- average speed counts the path driven spread over the time limit;
- the safety measure counts the worst value any episode of the job had
  (the episode's own value if that is worse), so "fast but crashed" is never
  safer than anything the job saw.

A metric that is missing (``min_distance_m`` is None when the robot never met
a human) counts as the best value the job saw for that measure (0 when none
had one), so no NaN or infinity enters a point.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

Direction = Literal["min", "max"]


@dataclass(frozen=True)
class Measure:
    """One axis of the plot.

    Attributes:
        name: the measure's name in the API and CLI.
        label: axis label with unit.
        direction: ``min`` when less is better, ``max`` when more is.
        keys: episode metrics summed into the measure.
    """

    name: str
    label: str
    direction: Direction
    keys: tuple[str, ...]

    def better(self, a: float, b: float) -> bool:
        """Whether ``a`` is strictly better than ``b``."""
        return a < b if self.direction == "min" else a > b

    def worst(self, values: Sequence[float]) -> float:
        return max(values) if self.direction == "min" else min(values)

    def best(self, values: Sequence[float]) -> float:
        return min(values) if self.direction == "min" else max(values)


#: progress measures (x axis)
PROGRESS: dict[str, Measure] = {
    "time_to_goal_s": Measure("time_to_goal_s", "time to goal [s]", "min", ("time_to_goal_s",)),
    "avg_speed": Measure("avg_speed", "average speed [m/s]", "max", ("avg_speed",)),
}

#: safety measures (y axis): the leap-blind metrics, personal space, distance, collisions
SAFETY: dict[str, Measure] = {
    "late_detections": Measure("late_detections", "late detections [count]", "min", ("late_detections",)),
    "hidden_collisions": Measure("hidden_collisions", "hidden collisions [count]", "min", ("hidden_collisions",)),
    "hidden_ps_entries": Measure("hidden_ps_entries", "hidden personal-space entries [count]", "min",
                                 ("hidden_ps_entries",)),
    "blind_overspeed": Measure("blind_overspeed", "blind overspeed [m]", "min", ("blind_overspeed",)),
    "personal_space_violations": Measure("personal_space_violations", "personal-space entries [count]", "min",
                                         ("personal_space_violations",)),
    "min_distance_m": Measure("min_distance_m", "minimum distance to a human [m]", "max", ("min_distance_m",)),
    "collisions": Measure("collisions", "collisions (human + wall) [count]", "min",
                          ("collisions_human", "collisions_wall")),
}


class MeasureError(ValueError):
    """An unknown measure name (lists the valid ones)."""


def progress_measure(name: str) -> Measure:
    """Raises: MeasureError naming the valid progress measures."""
    if name not in PROGRESS:
        raise MeasureError(f"unknown progress measure {name!r}; valid: {', '.join(PROGRESS)}")
    return PROGRESS[name]


def safety_measure(name: str) -> Measure:
    """Raises: MeasureError naming the valid safety measures."""
    if name not in SAFETY:
        raise MeasureError(f"unknown safety measure {name!r}; valid: {', '.join(SAFETY)}")
    return SAFETY[name]


@dataclass(frozen=True)
class Episode:
    """One finished episode of a setting, as the front needs it.

    Attributes:
        setting: the parameter values of its setting, by name.
        seed: episode seed.
        human_speed_mps: walker speed [m/s], None for the scenario's.
        metrics: the episode's flat metrics (``experiments.episode``).
        max_time_s: the episode's time limit [s].
        key: the episode's config hash (to open or re-run it).
    """

    setting: Mapping[str, float]
    seed: int
    human_speed_mps: float | None
    metrics: Mapping[str, Any]
    max_time_s: float
    key: str = ""

    @property
    def succeeded(self) -> bool:
        return bool(self.metrics.get("success", False))


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _raw(measure: Measure, metrics: Mapping[str, Any]) -> float | None:
    """Sum of the measure's keys; None when any is missing or not finite."""
    total = 0.0
    for key in measure.keys:
        value = _finite(metrics.get(key))
        if value is None:
            return None
        total += value
    return total


def progress_value(measure: Measure, episode: Episode) -> float:
    """The episode's progress, with a failure counted at the time limit."""
    limit_s = float(episode.max_time_s)
    if measure.name == "time_to_goal_s":
        if not episode.succeeded:
            return limit_s
        value = _raw(measure, episode.metrics)
        return limit_s if value is None else min(value, limit_s)
    if not episode.succeeded:
        path_m = _finite(episode.metrics.get("path_length_m")) or 0.0
        return path_m / limit_s if limit_s > 0 else 0.0
    value = _raw(measure, episode.metrics)
    return 0.0 if value is None else value


def safety_values(measure: Measure, episodes: Sequence[Episode]) -> list[float]:
    """Each episode's safety value, in order: failures at the job's worst, missing at its best."""
    raw = [_raw(measure, e.metrics) for e in episodes]
    seen = [v for v in raw if v is not None]
    worst = measure.worst(seen) if seen else 0.0
    best = measure.best(seen) if seen else 0.0
    out = []
    for episode, value in zip(episodes, raw, strict=True):
        if not episode.succeeded:
            out.append(worst if value is None else measure.worst([value, worst]))
        else:
            out.append(best if value is None else value)
    return out


@dataclass(frozen=True)
class Spread:
    """Mean and range of one measure over a setting's episodes."""

    mean: float
    lo: float
    hi: float
    std: float

    @staticmethod
    def of(values: Sequence[float]) -> Spread:
        n = len(values)
        mean = sum(values) / n
        var = sum((v - mean) ** 2 for v in values) / n
        return Spread(mean=mean, lo=min(values), hi=max(values), std=math.sqrt(var))


@dataclass(frozen=True)
class Point:
    """One parameter setting on the plot.

    Attributes:
        setting: parameter values by name.
        progress, safety: the two measures over its episodes.
        episodes: how many episodes it has.
        failures: how many of them failed (collision or time limit).
        keys: their config hashes, in seed order.
        on_front: no other point dominates it.
    """

    setting: dict[str, float]
    progress: Spread
    safety: Spread
    episodes: int
    failures: int
    keys: tuple[str, ...] = field(default=())
    on_front: bool = False


def dominates(a: tuple[float, float], b: tuple[float, float], measures: tuple[Measure, Measure]) -> bool:
    """Whether ``a`` is no worse than ``b`` in both measures and strictly better in one."""
    no_worse = all(not m.better(y, x) for m, x, y in zip(measures, a, b, strict=True))
    strictly = any(m.better(x, y) for m, x, y in zip(measures, a, b, strict=True))
    return no_worse and strictly


def front_mask(values: Sequence[tuple[float, float]], measures: tuple[Measure, Measure]) -> list[bool]:
    """For each value pair, whether no other pair dominates it (equal pairs do not dominate each other)."""
    return [not any(dominates(other, mine, measures) for other in values) for mine in values]


def _setting_key(setting: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted((k, float(v)) for k, v in setting.items()))


def build_points(episodes: Sequence[Episode], progress: Measure, safety: Measure) -> list[Point]:
    """One point per setting (in order of first appearance), the front marked.

    Args:
        episodes: every finished episode of the job.
        progress: x measure (``PROGRESS``).
        safety: y measure (``SAFETY``), scored over all of ``episodes``.
    """
    safe = safety_values(safety, episodes)
    groups: dict[tuple[tuple[str, float], ...], list[int]] = {}
    for i, episode in enumerate(episodes):
        groups.setdefault(_setting_key(episode.setting), []).append(i)
    points = []
    for key, members in groups.items():
        ordered = sorted(members, key=lambda i: (episodes[i].seed, episodes[i].human_speed_mps or 0.0))
        points.append(Point(
            setting=dict(key),
            progress=Spread.of([progress_value(progress, episodes[i]) for i in ordered]),
            safety=Spread.of([safe[i] for i in ordered]),
            episodes=len(ordered),
            failures=sum(1 for i in ordered if not episodes[i].succeeded),
            keys=tuple(episodes[i].key for i in ordered),
        ))
    mask = front_mask([(p.progress.mean, p.safety.mean) for p in points], (progress, safety))
    return [dataclasses.replace(p, on_front=on) for p, on in zip(points, mask, strict=True)]


#: the progress measures a plot shows unless one is asked for, in order of preference
DEFAULT_PROGRESS: tuple[str, ...] = ("time_to_goal_s", "avg_speed")
#: the safety measures a plot shows unless one is asked for, in order of preference: the leap-blind
#: metrics first, then personal space, distance and collisions
DEFAULT_SAFETY: tuple[str, ...] = ("late_detections", "blind_overspeed", "hidden_ps_entries",
                                   "personal_space_violations", "min_distance_m", "hidden_collisions", "collisions")
#: significant digits two point values are compared at (``distinct_values``)
DISTINCT_DIGITS = 9


def distinct_values(values: Sequence[float]) -> int:
    """How many different values ``values`` holds, compared at ``DISTINCT_DIGITS`` significant digits."""
    return len({float(f"{v:.{DISTINCT_DIGITS}g}") for v in values})


def _setting_means(episodes: Sequence[Episode], values: Sequence[float]) -> list[float]:
    groups: dict[tuple[tuple[str, float], ...], list[float]] = {}
    for episode, value in zip(episodes, values, strict=True):
        groups.setdefault(_setting_key(episode.setting), []).append(value)
    return [sum(v) / len(v) for v in groups.values()]


def choose_measures(episodes: Sequence[Episode], progress: str | None = None,
                    safety: str | None = None) -> tuple[Measure, Measure]:
    """The plot's two measures: those asked for, else the first of ``DEFAULT_PROGRESS`` /
    ``DEFAULT_SAFETY`` whose points (setting means) take two distinct values or more, so that the
    first plot of a job tells its settings apart (on ``overtake`` nobody is ever hidden, so
    late detections are 0 for every setting); the first of each list when none does.

    Raises:
        MeasureError: an unknown measure name.
    """
    x = progress_measure(progress) if progress is not None else None
    y = safety_measure(safety) if safety is not None else None
    if x is None:
        x = next((PROGRESS[n] for n in DEFAULT_PROGRESS
                  if distinct_values(_setting_means(episodes, [progress_value(PROGRESS[n], e) for e in episodes]))
                  >= 2), PROGRESS[DEFAULT_PROGRESS[0]])
    if y is None:
        y = next((SAFETY[n] for n in DEFAULT_SAFETY
                  if distinct_values(_setting_means(episodes, safety_values(SAFETY[n], episodes))) >= 2),
                 SAFETY[DEFAULT_SAFETY[0]])
    return x, y
