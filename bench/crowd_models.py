"""``peekpass bench crowd-models``: wall time of the built-in social-force crowd against JuPedSim's.

For each scene (the 50 m hallway with its default crowd and the four
hidden-people scenes; ``--humans N`` gives the hallway N random walkers for the step figure), both crowd models
(``sim.scenarios.CROWD_MODELS``) step the same scenario's people for
``--duration`` simulated seconds (default 20) in 0.05 s steps with the robot
walking its route's first leg at 1 m/s (then standing at its end); the figure is the median step time
[ms] and the agent-steps per second. Then one whole ``follow`` episode per
model (the cheapest planner, so the crowd's share shows) gives simulated
seconds per wall-clock second. Wall-clock figures on a shared machine suffer
from other processes: medians are printed beside totals.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from experiments.episode import run_episode
from sim.backend import SimBackend
from sim.layouts import LAYOUTS
from sim.scenarios import CROWD_MODELS, make_scenario, with_crowd_model

#: Scenes measured by default.
SCENES: tuple[str, ...] = ("hallway-50", *LAYOUTS)
DT_S = 0.05


def crowd_step_times(scene: str, crowd_model: str, duration_s: float, humans: int | None = None) -> dict[str, Any]:
    """Median step time and throughput of ``crowd_model`` on ``scene`` (seed 1000; ``humans`` random walkers)."""
    backend = SimBackend(with_crowd_model(make_scenario(scene, seed=1000, humans=humans), crowd_model))
    crowd = backend.crowd
    route = backend.route.waypoints_W
    leg = float(np.hypot(*(route[1] - route[0])))
    heading = (route[1] - route[0]) / max(leg, 1e-9)
    robot = route[0].copy()
    steps = max(1, int(round(duration_s / DT_S)))
    times = np.empty(steps)
    active = np.empty(steps)
    for k in range(steps):
        if np.hypot(*(robot - route[0])) < leg - DT_S:  # walk the first leg, then stand at its end
            robot = robot + heading * DT_S
        t0 = time.perf_counter()
        crowd.step(DT_S, robot, heading, 0.3)
        times[k] = time.perf_counter() - t0
        active[k] = crowd.active.sum()
    return {
        "slots": crowd.size,
        "mean_active": float(active.mean()),
        "step_ms_median": float(np.median(times) * 1e3),
        "step_ms_p95": float(np.percentile(times, 95) * 1e3),
        "agent_steps_per_s": float(active.sum() / times.sum()) if times.sum() > 0 else None,
    }


def episode_rate(scene: str, crowd_model: str) -> dict[str, Any]:
    """One ``follow`` episode (seed 1000): simulated seconds per wall-clock second."""
    result = run_episode(scene, "follow", seed=1000, crowd_model=crowd_model, panic=False)
    return {"outcome": result.metrics["outcome"], "elapsed_s": result.metrics["elapsed_s"],
            "wall_s": round(result.wall_time_s, 3), "real_time_factor": round(result.real_time_factor, 2)}


def run(args: argparse.Namespace) -> int:
    """Print the table (or ``--json``: one object, scene -> model -> figures)."""
    duration = float(args.duration) if getattr(args, "duration", None) else 20.0
    scenes = SCENES
    out: dict[str, dict[str, Any]] = {}
    for scene in scenes:
        out[scene] = {}
        for model in CROWD_MODELS:
            humans = args.humans if scene == "hallway-50" else None
            out[scene][model] = {**crowd_step_times(scene, model, duration, humans), "episode": episode_rate(scene, model)}
    if args.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    print(f"crowd step, {duration:g} simulated s in {DT_S} s steps, robot walking; then one follow episode")
    print(f"{'scene':<18} {'model':<13} {'slots':>5} {'active':>6} {'step ms':>8} {'p95 ms':>7} "
          f"{'agent-steps/s':>13} {'episode RTF':>11}")
    for scene, models in out.items():
        for model, f in models.items():
            print(f"{scene:<18} {model:<13} {f['slots']:>5} {f['mean_active']:>6.1f} {f['step_ms_median']:>8.3f} "
                  f"{f['step_ms_p95']:>7.3f} {f['agent_steps_per_s']:>13.0f} {f['episode']['real_time_factor']:>11.2f}")
    return 0
