"""``peekpass bench planner --scaling``: how the peek planner's tick grows with its work.

The tick of Sharma & How's planner ("Look Before You Leap", §IV) scores every
candidate against every tracked human's samples and every hypothetical human
(Psi). This sweep times ticks of the standard scene (``bench.planner``) while
one of the three sizes moves and the others stay at the standard workload:
candidates (the primitive tree's levels, 128 to 4096), tracked humans (0 to
100) and Psi samples (64 to 1024). It builds the planner with
``PlannerParams`` directly, so the server's tick-budget guard
(``app.runtime.tick_budget``), which refuses parameter sets that would not fit a
control tick, does not apply. Each point reports the median CPU time of the
tick and of each stage; ``growth_exponent`` is the log-log slope of the tick
time over the top half of each axis (1: linear), ``stage_growth_exponent``
the same per stage.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.scenes import DEFAULT_HUMANS, standard_scene
from planner.config import PlannerParams
from planner.peek_pass import make_peek_planner
from planner.state import Observation, RobotState
from planner.synthetic import hallway_observation
from planner.tick_cost import candidate_count

#: Candidate counts asked for (the nearest primitive trees are used).
CANDIDATES = (128, 256, 512, 1024, 2048, 4096)
#: Tracked humans.
HUMANS = (0, 10, 20, 50, 100)
#: Psi samples.
PSI = (64, 128, 256, 512, 1024)
#: Standard workload: Psi samples.
DEFAULT_PSI = 256
#: Ticks timed per point, after the warm-up.
TICKS = 8
WARMUP = 2


@dataclass(frozen=True)
class Point:
    """One timed point of the sweep.

    Attributes:
        axis: ``candidates``, ``humans`` or ``psi``.
        value: the size on that axis (the actual candidate count on the candidate axis).
        candidates, humans, psi: the whole workload of the point.
        cpu_ms_p50: median CPU time of a tick [ms].
        stage_cpu_ms_p50: median CPU time of each stage [ms].
    """

    axis: str
    value: int
    candidates: int
    humans: int
    psi: int
    cpu_ms_p50: float
    stage_cpu_ms_p50: dict[str, float]


def tree_levels(target: int) -> dict[str, int]:
    """First-primitive speed and turn levels whose candidate count is within 10 % of ``target``
    (else the nearest in ratio), the later primitives' levels kept at the defaults (3 x 5), with
    the shape nearest the default tree (5 x 7): the axis changes the tree's size, not its kind."""
    defaults = PlannerParams()
    branch = defaults.branch_speed_levels * defaults.branch_turn_levels
    best: tuple[bool, float, dict[str, int]] | None = None
    for fs, ft in itertools.product(range(2, 21), range(1, 32, 2)):
        ratio = abs(math.log((1 + fs * ft * branch) / target))
        shape = abs(math.log(fs / defaults.first_speed_levels)) + abs(math.log(ft / defaults.first_turn_levels))
        key = (ratio > math.log(1.1), ratio if ratio > math.log(1.1) else shape)
        if best is None or key < (best[0], best[1]):
            best = (key[0], key[1], {"first_speed_levels": fs, "first_turn_levels": ft})
    assert best is not None
    return best[2]


def _scene(humans: int, seed: int, time_s: float) -> Observation:
    if humans == 0:
        return hallway_observation(RobotState(10.0, -0.75, 0.0, 2.0), (), goal_x_m=48.0, time_s=time_s, track_hidden=True)
    return standard_scene(humans, np.random.default_rng(seed), time_s)


def time_point(axis: str, value: int, humans: int, psi: int, levels: dict[str, int], ticks: int = TICKS) -> Point:
    """Median CPU time of ``ticks`` ticks of ``peek`` with this workload (8 scenes, nudged each tick)."""
    planner = make_peek_planner(psi_samples=psi, **levels)
    scenes = [_scene(humans, k, 0.1 * k) for k in range(4)]
    cpu: list[float] = []
    stages: dict[str, list[float]] = {}
    for k in range(WARMUP + ticks):
        scene = scenes[k % len(scenes)]
        obs = Observation(**{**scene.__dict__, "time_s": 0.1 * k})
        start = time.process_time()
        planner.plan(obs)
        elapsed = (time.process_time() - start) * 1000.0
        if k < WARMUP:
            continue
        cpu.append(elapsed)
        for stage, ms in planner.last_stage_ms.items():
            stages.setdefault(stage, []).append(ms)
    return Point(
        axis=axis,
        value=value,
        candidates=candidate_count(planner.params),
        humans=humans,
        psi=psi,
        cpu_ms_p50=round(float(np.median(cpu)), 3),
        stage_cpu_ms_p50={s: round(float(np.median(v)), 3) for s, v in stages.items()},
    )


def sweep(
    candidates: tuple[int, ...] = CANDIDATES,
    humans: tuple[int, ...] = HUMANS,
    psi: tuple[int, ...] = PSI,
    ticks: int = TICKS,
) -> list[Point]:
    """Every point of the three axes, each at the standard workload on the other two."""
    standard: dict[str, int] = {}  # the default tree (526 candidates)
    points = []
    for target in candidates:
        levels = tree_levels(target)
        count = candidate_count(PlannerParams().with_changes(dict(levels)))
        points.append(time_point("candidates", count, DEFAULT_HUMANS, DEFAULT_PSI, levels, ticks))
    for h in humans:
        points.append(time_point("humans", h, h, DEFAULT_PSI, standard, ticks))
    for p in psi:
        points.append(time_point("psi", p, DEFAULT_HUMANS, p, standard, ticks))
    return points


def growth_exponent(points: list[Point], axis: str, stage: str | None = None) -> float | None:
    """Log-log slope of the tick time (or of one ``stage``'s) over the upper half of ``axis``
    (None with fewer than 2 positive sizes)."""
    rows = sorted(
        (p.value, p.cpu_ms_p50 if stage is None else p.stage_cpu_ms_p50.get(stage, 0.0))
        for p in points
        if p.axis == axis and p.value > 0
    )
    if len(rows) < 2:
        return None
    upper = rows[(len(rows) - 1) // 2 :]
    x = np.log([r[0] for r in upper])
    y = np.log([max(r[1], 1e-6) for r in upper])
    return round(float(np.polyfit(x, y, 1)[0]), 3)


def report(points: list[Point]) -> dict[str, Any]:
    """The sweep as plain data: the points and each axis's growth exponent."""
    axes = ("candidates", "humans", "psi")
    stages = sorted({stage for p in points for stage in p.stage_cpu_ms_p50})
    return {
        "points": [p.__dict__ for p in points],
        "growth_exponent": {axis: growth_exponent(points, axis) for axis in axes},
        "stage_growth_exponent": {axis: {s: growth_exponent(points, axis, s) for s in stages} for axis in axes},
    }


def plot(points: list[Point], path: str) -> None:
    """Tick CPU time against each axis (log-log, with a linear guide), one panel per axis, to ``path``."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, axis, label in zip(axes, ("candidates", "humans", "psi"), ("candidates", "tracked humans", "Psi samples"), strict=True):
        rows = sorted((p.value, p.cpu_ms_p50) for p in points if p.axis == axis)
        xs = np.array([r[0] for r in rows], dtype=float)
        ys = np.array([r[1] for r in rows])
        pos = xs > 0  # a size of 0 (no humans) cannot sit on a log axis: named in the label
        ax.plot(xs[pos], ys[pos], "o-", label="tick (CPU, median)")
        if pos.sum() >= 2:
            x0, y0 = xs[pos][0], ys[pos][0]
            ax.plot(xs[pos], y0 * xs[pos] / x0, "k:", label="linear from the first point")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xticks(xs[pos])
            ax.set_xticklabels([str(int(v)) for v in xs[pos]], fontsize=8)
        if (~pos).any():
            label += f" (0: {ys[~pos][0]:.1f} ms, off the log axis)"
        ax.set_xlabel(label)
        ax.set_ylabel("ms")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("peekpass bench planner --scaling (others at the standard workload)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
