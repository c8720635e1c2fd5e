"""``peekpass eval-distilled``: the distilled planner against peek on seeds no training saw.

Evidence for issue 21 (Sharma & How's proposed imitation of peek-and-pass):

- **Agreement.** Every tick of a ``distilled`` episode is also planned by a
  shadow ``peek`` planner on the same observation (its own labeller following
  the same trajectory): the share of ticks with the same maneuver label, the
  recall of PEEK and PASS (ticks peek labels so that distilled labels the
  same), the share with the same first primitive, and the auxiliary label
  head's agreement.
- **Paired episodes.** Each cell (scenario, walker speed, seed >= 1000) runs
  ``peek`` and ``distilled``; time to goal is compared as the mean paired ratio
  over cells both finish, and collisions, personal-space entries and the
  leap-blind metrics as paired differences per episode with a bootstrap 95 %
  upper bound checked against a margin fixed here before any run
  (``MARGINS``).
- **Fallback rate** of the guard, over all distilled ticks.

The cells are small slices of the length (R2), speed (R4) and occlusion (R6)
figures (``CELLS``); ``--seeds`` sets seeds per cell. One process, seeded.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from experiments.episode import run_episode
from experiments.errors import UsageError
from planner.distilled.planner import (
    DEFER_LABELS,
    DistilledPlanner,
    make_distilled_planner,
    plan_class,
)
from planner.distilled.policy import LABELS
from planner.peek_pass import PeekPassPlanner, make_peek_planner
from planner.state import Maneuver, Observation, Planner, PlanResult
from safety import Decision
from sim.backend import SimBackend

#: First evaluation seed (docs/DESIGN.md §4).
EVAL_SEED_START = 1000
#: (figure, scenario, walker speeds [m/s]) evaluated.
CELLS: tuple[tuple[str, str, tuple[float, ...]], ...] = (
    ("length", "hallway-25", (0.5, 1.5, 2.5)),
    ("length", "hallway-50", (0.5, 1.5)),
    ("speed", "hallway-50", (0.25, 1.0, 1.25, 2.0)),
    ("occlusion", "occluded-oncoming", (0.5, 1.0)),
    ("occlusion", "doorways", (0.5, 1.0)),
    ("occlusion", "crossing", (0.5, 1.0)),
    ("occlusion", "blind-corner", (0.5, 1.0)),
)
#: Episode time limit [s] (the figures' quick limit).
MAX_TIME_S = 30.0
#: Non-inferiority margins: the bootstrap 95 % upper bound of the paired mean difference
#: (distilled - peek, per episode) must stay at or below these. Fixed before the runs.
MARGINS: dict[str, float] = {
    "collisions": 0.05,
    "personal_space_violations": 0.5,
    "hidden_collisions": 0.05,
    "hidden_ps_entries": 0.25,
    "late_detections": 0.25,
    "blind_overspeed": 0.25,
}
#: Time to goal: the mean paired ratio distilled / peek must stay at or below this.
TIME_RATIO_MARGIN = 1.05


@dataclass
class Agreement:
    """Tick counts of the shadow comparison."""

    ticks: int = 0
    same_label: int = 0
    same_class: int = 0
    same_head_label: int = 0
    fallbacks: int = 0
    per_label: dict[str, list[int]] = field(default_factory=dict)  # peek label -> [ticks, distilled agreed]
    confusion: dict[str, dict[str, int]] = field(default_factory=dict)  # peek label -> distilled label -> ticks
    per_scenario: dict[str, list[int]] = field(default_factory=dict)  # scenario -> [ticks, same label, fallbacks]
    scenario: str = ""

    def add(self, mine: PlanResult, peek: PlanResult, same_class: bool) -> None:
        self.ticks += 1
        agreed = str(mine.maneuver) == str(peek.maneuver)
        cell = self.confusion.setdefault(str(peek.maneuver), {})
        cell[str(mine.maneuver)] = cell.get(str(mine.maneuver), 0) + 1
        scene = self.per_scenario.setdefault(self.scenario, [0, 0, 0])
        scene[0] += 1
        scene[1] += int(agreed)
        scene[2] += int(mine.extras.get("distilled_fallback", 0.0) > 0)
        self.same_label += int(agreed)
        self.same_class += int(same_class)
        head = LABELS[int(mine.extras.get("distilled_label", 0))]
        self.same_head_label += int(head == Maneuver(peek.maneuver))
        self.fallbacks += int(mine.extras.get("distilled_fallback", 0.0) > 0)
        row = self.per_label.setdefault(str(peek.maneuver), [0, 0])
        row[0] += 1
        row[1] += int(agreed)

    def report(self) -> dict[str, Any]:
        n = max(self.ticks, 1)
        return {
            "ticks": self.ticks,
            "label_agreement": self.same_label / n,
            "first_primitive_agreement": self.same_class / n,
            "label_head_agreement": self.same_head_label / n,
            "fallback_rate": self.fallbacks / n,
            "recall": {k: (v[1] / v[0] if v[0] else None) for k, v in sorted(self.per_label.items())},
            "peek_label_ticks": {k: v[0] for k, v in sorted(self.per_label.items())},
            "confusion": {k: dict(sorted(v.items())) for k, v in sorted(self.confusion.items())},
            "per_scenario": {
                k: {"ticks": v[0], "label_agreement": v[1] / max(v[0], 1), "fallback_rate": v[2] / max(v[0], 1)}
                for k, v in sorted(self.per_scenario.items())
            },
        }


def _shadow_hook(shadow: PeekPassPlanner, agreement: Agreement) -> Any:
    def on_tick(
        backend: SimBackend, planner: Planner, obs: Observation, result: PlanResult, decision: Decision | None
    ) -> None:
        peek = shadow.plan(obs)
        same = False
        if peek.chosen is not None and result.chosen is not None and obs.goal_W is not None:
            params = shadow.params
            v_max = float(min(params.v_max_mps or np.inf, obs.v_max_mps))
            same = plan_class(params, v_max, obs.robot, peek.chosen.states) == plan_class(
                params, v_max, obs.robot, result.chosen.states
            )
        agreement.add(result, peek, same)

    return on_tick


def _upper95(diffs: np.ndarray, rng: np.random.Generator, resamples: int = 2000) -> float:
    """Bootstrap 95 % upper bound (one-sided) of the mean of ``diffs``."""
    if diffs.size == 0:
        return float("nan")
    means = diffs[rng.integers(0, diffs.size, size=(resamples, diffs.size))].mean(axis=1)
    return float(np.quantile(means, 0.95))


def _collisions(m: dict[str, Any]) -> float:
    return float(m["collisions_human"]) + float(m["collisions_wall"])


def evaluate(
    seeds: int,
    progress: bool = True,
    defer: bool = True,
    first_seed: int = EVAL_SEED_START,
    defer_labels: frozenset[Maneuver] | None = None,
) -> dict[str, Any]:
    """Run every cell of ``CELLS`` for ``seeds`` seeds from ``first_seed`` with peek and distilled; the report.

    ``defer=False`` evaluates the guard alone (no label deferral: the policy drives every tick
    the caps allow). ``first_seed`` below 1000 runs the same cells on tuning seeds (for choosing
    the deferral rule before any held-out run). ``defer_labels`` replaces the shipped deferral
    set (``planner.distilled.guard.DEFER_LABELS``) when ``defer`` is on.
    """
    agreement = Agreement()
    rows: list[dict[str, Any]] = []
    cells = [(fig, sc, sp, first_seed + k) for fig, sc, speeds in CELLS for sp in speeds for k in range(seeds)]
    start = time.perf_counter()
    for fig, scenario, speed, seed in tqdm(cells, desc="eval-distilled", disable=not progress):
        peek = run_episode(scenario, make_peek_planner(seed=seed), seed=seed, human_speed=speed, max_time_s=MAX_TIME_S, panic=False)
        distilled: DistilledPlanner = make_distilled_planner(seed=seed)
        if not defer:
            distilled.defer_labels = frozenset()
        elif defer_labels is not None:
            distilled.defer_labels = defer_labels
        shadow = make_peek_planner(seed=seed)
        shadow.reset()
        agreement.scenario = f"{scenario}@{speed}"
        mine = run_episode(
            scenario, distilled, seed=seed, human_speed=speed, max_time_s=MAX_TIME_S, panic=False,
            on_tick=_shadow_hook(shadow, agreement),
        )
        row: dict[str, Any] = {"figure": fig, "scenario": scenario, "speed": speed, "seed": seed}
        for arm, m in (("peek", peek.metrics), ("distilled", mine.metrics)):
            row[f"{arm}_success"] = bool(m["success"])
            row[f"{arm}_time_to_goal_s"] = m["time_to_goal_s"]
            row[f"{arm}_collisions"] = _collisions(m)
            row[f"{arm}_planner_ms_mean"] = m["planner_ms_mean"]
            for key in MARGINS:
                if key != "collisions":
                    row[f"{arm}_{key}"] = float(m[key])
        row["distilled_fallback_rate"] = distilled.fallback_rate
        rows.append(row)
    rng = np.random.default_rng(0)
    both = [r for r in rows if r["peek_success"] and r["distilled_success"]]
    ratios = np.array([r["distilled_time_to_goal_s"] / r["peek_time_to_goal_s"] for r in both])
    safety = {}
    for key, margin in MARGINS.items():
        diffs = np.array([r[f"distilled_{key}"] - r[f"peek_{key}"] for r in rows])
        upper = _upper95(diffs, rng)
        safety[key] = {
            "peek_mean": float(np.mean([r[f"peek_{key}"] for r in rows])),
            "distilled_mean": float(np.mean([r[f"distilled_{key}"] for r in rows])),
            "mean_diff": float(diffs.mean()),
            "upper95_diff": upper,
            "margin": margin,
            "non_inferior": bool(upper <= margin),
        }
    ratio_mean = float(ratios.mean()) if ratios.size else float("nan")
    return {
        "episodes_per_arm": len(rows),
        "seeds_per_cell": seeds,
        "first_seed": first_seed,
        "defer_labels": defer,
        "deferred": sorted(str(m) for m in (frozenset() if not defer else defer_labels if defer_labels is not None else DEFER_LABELS)),
        "agreement": agreement.report(),
        "success": {
            "peek": float(np.mean([r["peek_success"] for r in rows])),
            "distilled": float(np.mean([r["distilled_success"] for r in rows])),
        },
        "time_to_goal": {
            "paired_cells": int(ratios.size),
            "mean_ratio": ratio_mean,
            "upper95_ratio": _upper95(ratios, rng) if ratios.size else float("nan"),
            "margin": TIME_RATIO_MARGIN,
            "within_margin": bool(ratio_mean <= TIME_RATIO_MARGIN),
        },
        "safety": safety,
        "planner_ms_mean": {
            "peek": float(np.mean([r["peek_planner_ms_mean"] for r in rows])),
            "distilled": float(np.mean([r["distilled_planner_ms_mean"] for r in rows])),
        },
        "rows": rows,
        "wall_s": round(time.perf_counter() - start, 1),
    }


def cli_eval(args: argparse.Namespace) -> int:
    """``peekpass eval-distilled [--seeds N] [--first-seed S] [--no-defer | --defer L,L] [--json] [--out FILE]``."""
    seeds = int(args.seeds)
    if seeds < 1:
        raise UsageError(f"--seeds must be >= 1, got {seeds}")
    first = int(getattr(args, "first_seed", EVAL_SEED_START))
    if first < 0:
        raise UsageError(f"--first-seed must be >= 0, got {first}")
    labels: frozenset[Maneuver] | None = None
    if getattr(args, "defer", None) is not None:
        try:
            labels = frozenset(Maneuver(name.strip().upper()) for name in args.defer.split(",") if name.strip())
        except ValueError as exc:
            raise UsageError(f"--defer takes maneuver labels ({', '.join(Maneuver)}): {exc}") from exc
    no_defer = bool(getattr(args, "no_defer", False)) or labels == frozenset()
    report = evaluate(seeds, progress=not args.json, defer=not no_defer, first_seed=first, defer_labels=labels)
    if args.out:
        with open(args.out, "w") as handle:
            json.dump(report, handle, indent=2)
    summary = {k: v for k, v in report.items() if k != "rows"}
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0
