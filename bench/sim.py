"""``peekpass bench sim``: crowd throughput, sensor-update time and episode speed.

Three figures, each against its target (issue #2):

- crowd: social-force steps (Helbing & Molnár 1995) of ``--humans`` humans
  (default 50) on the 50 m hallway with the robot present, in agent-steps/s
  (target >= 100,000); pysocialforce steps the same humans on the same hallway
  (walls as its line obstacles, the same 0.05 s step) in the same run and the
  ratio is printed (aim: 10x);
- sensors: one full sensor update (1440 lidar rays, both camera fans, the
  visibility grid) among the same crowd, median and p95 [ms] (target <= 3 ms);
- episode: ``hallway-100`` with the ``follow`` planner, simulated seconds per
  wall-clock second (target >= 25x), median of three runs.

Wall-clock figures on a shared machine suffer from other processes; medians
of per-call times (and CPU-time figures) are printed beside the totals, and
the ``targets_met`` verdicts use the medians.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from typing import Any

import numpy as np

from experiments.episode import run_episode
from experiments.errors import UsageError
from sim.backend import SimBackend
from sim.scenarios import make_scenario

CROWD_TARGET_AGENT_STEPS = 100_000.0
SENSOR_TARGET_MS = 3.0
EPISODE_TARGET_RTF = 25.0


def _crowd(humans: int, steps: int) -> tuple[dict[str, float], SimBackend]:
    backend = SimBackend(make_scenario("hallway-50", seed=0, humans=max(humans - 1, 0)))
    crowd = backend.crowd
    robot_xy = backend.robot.position_W
    robot_v = np.array([1.0, 0.0])
    for _ in range(50):
        crowd.step(0.05, robot_xy, robot_v, 0.3)
    times = np.empty(steps)
    active = np.empty(steps)
    cpu_start = time.process_time()
    start = time.perf_counter()
    for k in range(steps):
        t0 = time.perf_counter()
        crowd.step(0.05, robot_xy, robot_v, 0.3)
        times[k] = time.perf_counter() - t0
        active[k] = crowd.active.sum()
    total = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    agent_steps = float(active.sum())
    # Best of ten equal blocks, as timeit advises for a machine shared with other work.
    blocks = np.array_split(np.arange(steps), 10)
    best_block = max(active[b].sum() / times[b].sum() for b in blocks if len(b))
    return {
        "agent_steps_per_s_best_block": float(best_block),
        "humans": float(crowd.size),
        "agent_steps_per_cpu_s": agent_steps / cpu,
        "steps_per_s": steps / total,
        "agent_steps_per_s": agent_steps / total,
        "agent_steps_per_s_at_median_step": crowd.size / float(np.median(times)),
        "step_ms_median": float(np.median(times) * 1e3),
        "step_ms_p95": float(np.percentile(times, 95) * 1e3),
    }, backend


def _import_pysocialforce() -> Any:
    """Import pysocialforce without its import-time side effects.

    On import it sets the root logger to DEBUG with a console handler (numba
    then floods stderr) and opens ``file.log`` in the working directory; import
    it from a scratch directory and undo the logging changes.
    """
    root = logging.getLogger()
    level, handlers = root.level, list(root.handlers)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as scratch:
        os.chdir(scratch)
        logging.disable(logging.CRITICAL)
        try:
            import pysocialforce
        finally:
            os.chdir(cwd)
            logging.disable(logging.NOTSET)
            for handler in root.handlers[:]:
                if handler not in handlers:
                    root.removeHandler(handler)
                    handler.close()
            root.setLevel(level)
    return pysocialforce


def _pysocialforce(backend: SimBackend, steps: int) -> dict[str, float] | None:
    try:
        psf = _import_pysocialforce()
    except ImportError:
        return None
    crowd = backend.crowd
    act = crowd.active
    pos = crowd.positions_W[act]
    vel = crowd.velocities_W[act]
    goal_x = np.where(crowd.directions[act] > 0, backend.hallway_length_m + 5.0, -5.0)
    state = np.column_stack([pos, vel, goal_x, pos[:, 1]])
    h = backend.hallway.half_width_m
    length = backend.hallway_length_m
    walls = [(0.0, length, h, h), (0.0, length, -h, -h)]
    sim = psf.Simulator(state, groups=None, obstacles=walls)
    sim.peds.step_width = 0.05
    sim.step(5)  # numba compilation
    n = sim.peds.size()
    start = time.perf_counter()
    sim.step(steps)
    total = time.perf_counter() - start
    return {"humans": float(n), "steps_per_s": steps / total, "agent_steps_per_s": n * steps / total}


def _sensors(backend: SimBackend, updates: int) -> dict[str, float]:
    s = backend.robot.state
    crowd = backend.crowd
    positions = np.where(crowd.active[:, None], crowd.positions_W, np.inf)
    sensor_times = np.empty(updates)
    for k in range(updates):
        t0 = time.perf_counter()
        backend.sensors.update(s.x_m + 0.01 * k, s.y_m, 0.002 * k, positions, crowd.radii_m)
        sensor_times[k] = time.perf_counter() - t0
    observe_times = np.empty(updates)
    for k in range(updates):
        t0 = time.perf_counter()
        backend.observe()
        observe_times[k] = time.perf_counter() - t0
    return {
        "update_ms_median": float(np.median(sensor_times) * 1e3),
        "update_ms_p95": float(np.percentile(sensor_times, 95) * 1e3),
        "observe_ms_median": float(np.median(observe_times) * 1e3),
        "observe_ms_p95": float(np.percentile(observe_times, 95) * 1e3),
    }


def _episode(runs: int) -> dict[str, Any]:
    rtf, rtf_cpu = [], []
    result = None
    for _ in range(runs):
        cpu_start = time.process_time()
        result = run_episode("hallway-100", "follow", seed=0)
        cpu = time.process_time() - cpu_start
        rtf.append(result.real_time_factor)
        rtf_cpu.append(float(result.metrics["elapsed_s"]) / cpu)
    assert result is not None
    return {
        "runs": runs,
        "outcome": result.metrics["outcome"],
        "sim_s": float(result.metrics["elapsed_s"]),
        "wall_s": result.wall_time_s,
        "real_time_factor": float(np.median(rtf)),
        "real_time_factor_min": float(np.min(rtf)),
        "real_time_factor_cpu": float(np.median(rtf_cpu)),
    }


def run(args: argparse.Namespace) -> int:
    """Run the simulator benchmark and print a table (or one JSON object with ``--json``)."""
    humans = 50 if args.humans is None else int(args.humans)
    if humans < 1:
        raise UsageError(f"--humans must be >= 1, got {humans}")
    repeats = 1 if args.repeats is None else max(int(args.repeats), 1)
    crowd_stats, backend = _crowd(humans, steps=2000 * repeats)
    psf_stats = _pysocialforce(backend, steps=100 * repeats)
    sensor_stats = _sensors(backend, updates=500 * repeats)
    episode_stats = _episode(runs=3 * repeats)
    ratio = crowd_stats["agent_steps_per_s"] / psf_stats["agent_steps_per_s"] if psf_stats else None
    report: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]},
        "crowd": crowd_stats,
        "pysocialforce": psf_stats,
        "ratio_vs_pysocialforce": ratio,
        "sensors": sensor_stats,
        "episode_hallway100_follow": episode_stats,
        "targets_met": {
            "crowd_agent_steps": crowd_stats["agent_steps_per_s_at_median_step"] >= CROWD_TARGET_AGENT_STEPS,
            "sensor_update_ms": sensor_stats["update_ms_median"] <= SENSOR_TARGET_MS,
            "episode_real_time": episode_stats["real_time_factor"] >= EPISODE_TARGET_RTF,
        },
    }
    if args.json:
        print(json.dumps(report, sort_keys=True))
        return 0
    c, s, e = crowd_stats, sensor_stats, episode_stats
    print(f"machine: {os.cpu_count()} CPUs, 1-min load {os.getloadavg()[0]:.2f}")
    print(
        f"crowd ({int(c['humans'])} humans, hallway-50): {c['steps_per_s']:.0f} steps/s, "
        f"{c['agent_steps_per_s']:.0f} agent-steps/s (target >= {CROWD_TARGET_AGENT_STEPS:.0f}; "
        f"{c['agent_steps_per_s_at_median_step']:.0f} at the median step time, "
        f"{c['agent_steps_per_s_best_block']:.0f} in the best tenth, "
        f"{c['agent_steps_per_cpu_s']:.0f} per CPU-second); "
        f"step median {c['step_ms_median']:.3f} ms, p95 {c['step_ms_p95']:.3f} ms"
    )
    if psf_stats:
        print(
            f"pysocialforce (same hallway, {int(psf_stats['humans'])} humans): "
            f"{psf_stats['agent_steps_per_s']:.0f} agent-steps/s; ratio {ratio:.1f}x (aim >= 10x)"
        )
    else:
        print("pysocialforce: not installed (dev extra), ratio not measured")
    print(
        f"sensor update (1440 rays + 2 cameras + visibility grid): median {s['update_ms_median']:.3f} ms, "
        f"p95 {s['update_ms_p95']:.3f} ms (target <= {SENSOR_TARGET_MS} ms); full observe() median "
        f"{s['observe_ms_median']:.3f} ms"
    )
    print(
        f"hallway-100 + follow ({e['runs']} runs of {e['sim_s']:.1f} sim s): median "
        f"{e['real_time_factor']:.1f}x real time, worst {e['real_time_factor_min']:.1f}x "
        f"({e['real_time_factor_cpu']:.1f}x per CPU-second; "
        f"target >= {EPISODE_TARGET_RTF:.0f}x), outcome {e['outcome']}"
    )
    return 0
