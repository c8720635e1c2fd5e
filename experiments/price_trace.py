"""Where the price of safety comes from: speed and fail-safe bound along the hallway, with nobody to meet.

Two of R6's scenes are rebuilt with fewer people, so that whatever slows the shipped stack
is the fail-safe's bound on hidden space alone:

- ``doorways`` with nobody at all (the doors and rooms stay, empty);
- ``occluded-oncoming`` with only the slow walker ahead (no hidden oncoming walker exists).

Peek as shipped and blind raw drive each; the figure shows the robot's speed and, as
shipped, ``failsafe_v_bound_mps`` against the distance along the hallway::

    python -m experiments.price_trace --out docs/figures/failsafe-price.png [--lead-speed 1.0] [--seed 0] [--table]

It prints each run's time to goal and the ratio (peek as shipped over blind raw).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from experiments.episode import run_episode
from planner.registry import make_episode_planner
from planner.state import Observation, PlanResult
from safety import Decision
from sim.backend import SimBackend
from sim.scenarios import make_scenario
from sim.scene import Scenario


@dataclass(frozen=True)
class Trace:
    """One run: per tick the robot's x, speed and the fail-safe's bound (nan on the raw stack).

    Attributes:
        label: what ran.
        x_m, v_mps, bound_mps: ``(T,)`` per tick.
        outcome: the episode's outcome.
        time_to_goal_s: None unless it reached the goal.
    """

    label: str
    x_m: np.ndarray
    v_mps: np.ndarray
    bound_mps: np.ndarray
    outcome: str
    time_to_goal_s: float | None


#: The slow walker's speeds of ``--table`` [m/s].
TABLE_LEAD_SPEEDS_MPS = (0.5, 1.0, 1.5)


def empty(name: str, seed: int) -> Scenario:
    """The scene ``name`` with nobody in it (its walls, doors and rooms stay)."""
    return dataclasses.replace(make_scenario(name, seed=seed, density=0.0), placed=())


def empty_doorways(seed: int) -> Scenario:
    """``doorways`` with nobody in it."""
    return empty("doorways", seed)


def lead_only(seed: int, lead_speed_mps: float) -> Scenario:
    """``occluded-oncoming`` with the slow walker ahead only (its hidden oncoming walkers removed)."""
    scenario = make_scenario("occluded-oncoming", seed=seed, density=0.0, human_speed=lead_speed_mps)
    return dataclasses.replace(scenario, placed=tuple(h for h in scenario.placed if h.role != "hidden-oncoming"))


def trace(scenario: Scenario, seed: int, raw: bool, max_time_s: float | None = None) -> Trace:
    """Peek as shipped (``raw`` False) or blind raw through ``scenario``."""
    xs: list[float] = []
    vs: list[float] = []
    bounds: list[float] = []

    def tick(backend: SimBackend, planner: object, obs: Observation, plan: PlanResult, decision: Decision | None) -> None:
        xs.append(obs.robot.x_m)
        vs.append(obs.robot.v_mps)
        bounds.append(float(plan.extras.get("failsafe_v_bound_mps", np.nan)))

    name = "blind" if raw else "peek"
    result = run_episode(scenario, make_episode_planner(name, seed), seed=seed, raw=raw, panic=False,
                         on_tick=tick, max_time_s=max_time_s)
    m = result.metrics
    return Trace(f"{name} {'raw' if raw else 'shipped'}", np.array(xs), np.array(vs), np.array(bounds),
                 str(m["outcome"]), m.get("time_to_goal_s"))


def figure(panels: Sequence[tuple[str, Sequence[Trace]]], path: Path) -> None:
    """One panel per scene: speed of each run and the shipped run's bound against x."""
    fig = Figure(figsize=(7.0, 2.6 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (title, runs) in zip(axes, panels, strict=True):
        for run in runs:
            ax.plot(run.x_m, run.v_mps, linewidth=1.5, label=f"{run.label}: speed")
            if np.isfinite(run.bound_mps).any():
                ax.plot(run.x_m, run.bound_mps, linewidth=1, linestyle="--", label=f"{run.label}: fail-safe bound")
        ax.set_title(title, fontsize="medium")
        ax.set_ylabel("m/s")
        ax.set_ylim(0.0, 3.3)
        ax.legend(fontsize="x-small", loc="lower right")
    axes[-1].set_xlabel("x along the hallway [m]")
    fig.savefig(path, dpi=120)


def _line(title: str, runs: Sequence[Trace]) -> str:
    times = {r.label: r.time_to_goal_s for r in runs}
    text = ", ".join(f"{r.label} {r.outcome} {r.time_to_goal_s if r.time_to_goal_s is not None else '-'} s" for r in runs)
    shipped, raw = times.get("peek shipped"), times.get("blind raw")
    ratio = f"; ratio {shipped / raw:.3f}" if shipped and raw else ""
    return f"{title}: {text}{ratio}"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.price_trace", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="the figure (PNG)")
    ap.add_argument("--seed", type=int, default=0, help="scene seed (below 1000: a tuning seed)")
    ap.add_argument("--lead-speed", type=float, default=1.0, help="the slow walker's speed [m/s]")
    ap.add_argument("--max-time", type=float, default=None, help="episode time limit [s] (default: the scene's)")
    ap.add_argument("--table", action="store_true",
                    help="also print the ratios of crossing and blind-corner emptied, and of the slow walker "
                         "alone at 0.5, 1.0 and 1.5 m/s")
    args = ap.parse_args(argv)
    if args.table:
        extra = [(f"{name}, nobody in it", empty(name, args.seed)) for name in ("crossing", "blind-corner")]
        extra += [(f"occluded-oncoming, the {v:g} m/s walker ahead only", lead_only(args.seed, v))
                  for v in TABLE_LEAD_SPEEDS_MPS]
        for title, scenario in extra:
            runs = [trace(scenario, args.seed, raw=raw, max_time_s=args.max_time) for raw in (False, True)]
            print(_line(title, runs))
    panels = []
    for title, scenario in (("doorways, nobody in it", empty_doorways(args.seed)),
                            (f"occluded-oncoming, the {args.lead_speed:g} m/s walker ahead only",
                             lead_only(args.seed, args.lead_speed))):
        runs = [trace(scenario, args.seed, raw=False, max_time_s=args.max_time),
                trace(scenario, args.seed, raw=True, max_time_s=args.max_time)]
        print(_line(title, runs))
        panels.append((title, runs))
    figure(panels, args.out)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
