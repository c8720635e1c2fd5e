"""``peekpass bench sim``: crowd throughput, sensor-update time and episode speed.

Three figures, each against its target (issues #2 and #20):

- crowd: social-force steps (Helbing & Molnár 1995) of ``--humans`` humans
  (default 50) on the 50 m hallway with the robot present, in agent-steps/s
  (target >= 300,000, issue #20), with the compiled kernels
  (``sim.fast``); the numpy reference steps the same crowd in the
  same run (``reference_numpy``, and the speedup), and pysocialforce steps
  the same humans on the same hallway (walls as its line obstacles, the same
  0.05 s step) and the ratio is printed (aim: 10x);
- sensors: one full sensor update (1440 lidar rays, both camera fans, the
  visibility grid) among the same crowd, median and p95 [ms] (target <= 3 ms);
- episode: ``hallway-100`` with the ``follow`` planner, simulated seconds per
  wall-clock second (target >= 25x), median of three runs.

Wall-clock figures on a shared machine suffer from other processes; medians
of per-call times (and CPU-time figures) are printed beside the totals, and
the ``targets_met`` verdicts use the medians.

``--scaling`` instead measures the crowd step from 10 to 1000 humans at
constant density (one human per metre of the 3 m hallway, the 50-human
figure's density: the hallway is as many metres long as there are humans),
with the default kernels (dense below ``sim.crowd_grid.GRID_MIN_HUMANS``,
the neighbour grid from there), the dense compiled step and the numpy
reference, and writes ``crowd-scaling.csv`` and ``crowd-scaling.png`` to
``docs/figures`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments.episode import run_episode
from experiments.errors import UsageError
from sim.backend import SimBackend
from sim.crowd import Crowd
from sim.scenarios import make_scenario

CROWD_TARGET_AGENT_STEPS = 300_000.0
SENSOR_TARGET_MS = 3.0
EPISODE_TARGET_RTF = 25.0


def _with_kernels(crowd: Crowd, kernels: str) -> Crowd:
    """A copy of ``crowd``'s humans stepped with ``kernels`` (same state, same re-entry seed)."""
    return Crowd(
        crowd.hallway, crowd.positions_W, crowd.directions, crowd.desired_speeds_mps, crowd.lane_y_m,
        crowd.radii_m, np.random.default_rng(0), crowd.params, crowd.respawn, crowd.routes, crowd.depart_s,
        kernels=kernels,
    )


def _crowd(humans: int, steps: int, kernels: str | None = None) -> tuple[dict[str, Any], SimBackend]:
    backend = SimBackend(make_scenario("hallway-50", seed=0, humans=max(humans - 1, 0)))
    crowd = backend.crowd if kernels is None else _with_kernels(backend.crowd, kernels)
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
        "kernels": crowd.kernels,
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


#: Crowd sizes of the ``--scaling`` curve.
SCALING_HUMANS = (10, 20, 50, 100, 200, 300, 500, 1000)
#: Slowest variants stop here (the numpy reference forms all N^2 pairs).
SCALING_REFERENCE_MAX = 1000


def _scaling_crowd(humans: int, kernels: str, grid: bool | None) -> tuple[Crowd, np.ndarray]:
    """``humans`` humans in a hallway of ``humans`` metres (constant density), and the robot's position.

    ``grid``: True forces the neighbour grid, False the dense step, None leaves the crowd's own choice.
    """
    scenario = dataclasses.replace(make_scenario("hallway-50", seed=0, humans=humans - 1), length_m=float(humans))
    backend = SimBackend(scenario)
    crowd = _with_kernels(backend.crowd, kernels)
    if grid is not None:
        crowd.grid_min_humans = 1 if grid else humans + 1
    return crowd, backend.robot.position_W


def _step_times(crowd: Crowd, robot_xy: np.ndarray, steps: int) -> tuple[float, float]:
    """Median wall time of one step [s] and CPU seconds per agent-step, after 20 warm-up steps."""
    robot_v = np.array([1.0, 0.0])
    for _ in range(20):
        crowd.step(0.05, robot_xy, robot_v, 0.3)
    times = np.empty(steps)
    agents = 0
    cpu_start = time.process_time()
    for k in range(steps):
        t0 = time.perf_counter()
        crowd.step(0.05, robot_xy, robot_v, 0.3)
        times[k] = time.perf_counter() - t0
        agents += int(crowd.active.sum())
    return float(np.median(times)), (time.process_time() - cpu_start) / max(agents, 1)


def scaling(counts: tuple[int, ...] = SCALING_HUMANS, steps: int = 200, reference_max: int = SCALING_REFERENCE_MAX) -> list[dict[str, Any]]:
    """Step time against crowd size at constant density, one row per size.

    Columns: ``default`` (the kernels a crowd picks: dense, then the grid),
    ``grid`` (the neighbour grid at every size), ``dense`` (compiled, all
    pairs), ``numpy`` (the reference); median step [ms], agent-steps/s at the
    median, and CPU microseconds per agent-step.
    """
    rows: list[dict[str, Any]] = []
    for n in counts:
        row: dict[str, Any] = {"humans": n}
        variants = [("default", "numba", None), ("grid", "numba", True), ("dense", "numba", False), ("numpy", "numpy", False)]
        for name, kernels, grid in variants:
            if name in ("dense", "numpy") and n > reference_max:
                row[f"{name}_step_ms"] = row[f"{name}_agent_steps_per_s"] = row[f"{name}_cpu_us_per_agent_step"] = None
                continue
            crowd, robot_xy = _scaling_crowd(n, kernels, grid)
            k_steps = steps if name != "numpy" else max(steps * 50 // n, 10)
            median_s, cpu_per_agent = _step_times(crowd, robot_xy, k_steps)
            row[f"{name}_step_ms"] = median_s * 1e3
            row[f"{name}_agent_steps_per_s"] = crowd.size / median_s
            row[f"{name}_cpu_us_per_agent_step"] = cpu_per_agent * 1e6
        rows.append(row)
    return rows


def write_scaling(rows: list[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """``crowd-scaling.csv`` and a log-log plot ``crowd-scaling.png`` of step time against humans."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = out_dir / "crowd-scaling.csv", out_dir / "crowd-scaling.png"
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    labels = {
        "default": "default (dense below 256, then the grid)",
        "grid": "neighbour grid (5 m cutoff)",
        "dense": "compiled, all pairs (bit-exact)",
        "numpy": "numpy reference",
    }
    for name, label in labels.items():
        pts = [(r["humans"], r[f"{name}_step_ms"]) for r in rows if r[f"{name}_step_ms"] is not None]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label)
    ns = np.array([r["humans"] for r in rows], dtype=float)
    last = rows[-1]["grid_step_ms"]
    ax.plot(ns, last * ns / ns[-1], linestyle=":", color="grey", label="linear (through the grid's last point)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("humans (hallway length = humans x 1 m, 3 m wide)")
    ax.set_ylabel("median crowd step [ms]")
    ax.set_title("Crowd step against crowd size at constant density")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    plt.close(fig)
    return csv_path, png_path


def _run_scaling(args: argparse.Namespace) -> int:
    rows = scaling()
    out_dir = Path(args.out) if getattr(args, "out", None) else Path(__file__).resolve().parent.parent / "docs" / "figures"
    csv_path, png_path = write_scaling(rows, out_dir)
    if args.json:
        print(json.dumps({"machine": {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]}, "rows": rows}))
        return 0
    print(f"machine: {os.cpu_count()} CPUs, 1-min load {os.getloadavg()[0]:.2f}")
    print("humans  default ms  agent-steps/s  CPU us/agent-step   grid ms  dense ms  numpy ms")
    for r in rows:
        dense = "-" if r["dense_step_ms"] is None else f"{r['dense_step_ms']:.3f}"
        ref = "-" if r["numpy_step_ms"] is None else f"{r['numpy_step_ms']:.3f}"
        print(
            f"{r['humans']:6d}  {r['default_step_ms']:10.3f}  {r['default_agent_steps_per_s']:13.0f}  "
            f"{r['default_cpu_us_per_agent_step']:17.2f}  {r['grid_step_ms']:8.3f}  {dense:>8}  {ref:>8}"
        )
    print(f"written: {csv_path}, {png_path}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the simulator benchmark and print a table (or one JSON object with ``--json``)."""
    if getattr(args, "scaling", False):
        return _run_scaling(args)
    humans = 50 if args.humans is None else int(args.humans)
    if humans < 1:
        raise UsageError(f"--humans must be >= 1, got {humans}")
    repeats = 1 if args.repeats is None else max(int(args.repeats), 1)
    crowd_stats, backend = _crowd(humans, steps=2000 * repeats)
    reference_stats, _ = _crowd(humans, steps=500 * repeats, kernels="numpy")
    speedup = reference_stats["step_ms_median"] / crowd_stats["step_ms_median"]
    psf_stats = _pysocialforce(backend, steps=100 * repeats)
    sensor_stats = _sensors(backend, updates=500 * repeats)
    episode_stats = _episode(runs=3 * repeats)
    ratio = crowd_stats["agent_steps_per_s"] / psf_stats["agent_steps_per_s"] if psf_stats else None
    report: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]},
        "crowd": crowd_stats,
        "reference_numpy": reference_stats,
        "speedup_vs_numpy_at_median_step": speedup,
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
        f"step median {c['step_ms_median']:.3f} ms, p95 {c['step_ms_p95']:.3f} ms ({c['kernels']} kernels)"
    )
    print(
        f"numpy reference (same crowd, same run): step median {reference_stats['step_ms_median']:.3f} ms, "
        f"{reference_stats['agent_steps_per_s_at_median_step']:.0f} agent-steps/s at the median; "
        f"speedup {speedup:.2f}x"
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
