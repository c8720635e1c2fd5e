"""The golden set: recorded behaviour that a refactor must not change.

Two parts, both written by ``peekpass golden record`` and checked by
``peekpass golden check`` (and by ``tests/experiments/test_golden.py``):

- **episodes**: the deterministic ``peekpass run --json`` metrics of twelve
  closed-loop episodes (planners peek, nopeek, follow, cadrl, psmm, hateb on
  scenarios overtake and hallway-25, seed 0). A refactor that keeps every
  floating-point summation in order reproduces them exactly.
- **open loop**: 200 observations recorded once from a peek episode in
  hallway-50 (seed 0), stored as plain arrays, and the peek planner's
  per-candidate cost terms (one array per term over every candidate) and
  chosen command on each of them. A refactor that legitimately reorders a
  sum (splitting a term in two, say) must keep every term within 1e-9
  relative and every chosen command identical.

A change that alters behaviour on purpose regenerates the set with
``peekpass golden record`` and says so in its commit.

The set is recorded under the locked install (``requirements.lock``): the
episodes compare exactly, so a numpy or scipy patch release that moves a sum
by one ulp shows here. The CPU moves sums too: numpy and OpenBLAS pick their
kernels by the instructions the CPU has (numpy's AVX-512 sine and cosine
are not libm's), and HATEB and PSMM episodes recorded on a CPU with
AVX-512 did not reproduce on an AMD EPYC with AVX2 only. So the episodes run
in a child process under ``PINNED_DISPATCH``: numpy without its AVX-512 kernels, OpenBLAS on its Haswell
kernels and one thread, which every x86-64 CPU with AVX2 runs alike.
``peekpass golden sensitivity --planner NAME`` says how much such a nudge
matters to a planner: it re-plans the recorded observations with the robot
moved by 1e-12 m and reports how far the commands move.
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import pickle
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from experiments.episode import run_episode
from planner.peek_pass import PeekPassPlanner
from planner.registry import make_planner
from planner.state import GridSpec, HumanTrack, Observation, RobotState
from sim.backend import SimBackend
from sim.scenarios import make_scenario

#: Where the set lives in the repository.
DEFAULT_DIR = Path(__file__).resolve().parent.parent / "tests" / "golden"
EPISODE_PLANNERS = ("peek", "nopeek", "follow", "cadrl", "psmm", "hateb")
EPISODE_SCENARIOS = ("overtake", "hallway-25")
OPEN_LOOP_SCENARIO = "hallway-50"
OPEN_LOOP_TICKS = 200
#: Relative tolerance of open-loop cost terms.
RTOL = 1e-9

EPISODES_FILE = "episodes.json"
OBSERVATIONS_FILE = "observations.pkl.gz"
OPEN_LOOP_FILE = "open_loop.npz"
#: Environment of the child process that runs the episodes: the same kernels on any x86-64 CPU
#: with AVX2 (numpy reads these when it is imported, OpenBLAS when it is loaded).
PINNED_DISPATCH = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
}
#: Longest the child process may take to run the twelve episodes [s].
EPISODES_TIMEOUT_S = 900.0


# -- observations as plain data (robust to moves of the classes) -----------------
def observation_to_plain(obs: Observation) -> dict[str, Any]:
    """An observation as dicts, lists, floats and arrays only."""
    return {
        "time_s": obs.time_s,
        "robot": [obs.robot.x_m, obs.robot.y_m, obs.robot.theta_rad, obs.robot.v_mps, obs.robot.omega_radps],
        "goal_W": None if obs.goal_W is None else np.asarray(obs.goal_W, dtype=float),
        "tracks": [
            {
                "track_id": t.track_id,
                "position_W": np.asarray(t.position_W, dtype=float),
                "velocity_W": np.asarray(t.velocity_W, dtype=float),
                "history_W": np.asarray(t.history_W, dtype=float),
                "history_dt_s": t.history_dt_s,
                "radius_m": t.radius_m,
            }
            for t in obs.tracks
        ],
        "grid": [obs.grid.origin_x_m, obs.grid.origin_y_m, obs.grid.resolution_m, obs.grid.rows, obs.grid.cols],
        "static_occupied": np.asarray(obs.static_occupied, dtype=bool),
        "visible": np.asarray(obs.visible, dtype=bool),
        "laser_W": np.asarray(obs.laser_W, dtype=float),
        "robot_radius_m": obs.robot_radius_m,
        "v_max_mps": obs.v_max_mps,
    }


def observation_from_plain(d: dict[str, Any]) -> Observation:
    """Inverse of ``observation_to_plain``."""
    ox, oy, res, rows, cols = d["grid"]
    return Observation(
        time_s=float(d["time_s"]),
        robot=RobotState(*(float(v) for v in d["robot"])),
        goal_W=d["goal_W"],
        tracks=tuple(HumanTrack(**t) for t in d["tracks"]),
        grid=GridSpec(float(ox), float(oy), float(res), int(rows), int(cols)),
        static_occupied=d["static_occupied"],
        visible=d["visible"],
        laser_W=d["laser_W"],
        robot_radius_m=float(d["robot_radius_m"]),
        v_max_mps=float(d["v_max_mps"]),
    )


# -- recording --------------------------------------------------------------------
def record_observations(ticks: int = OPEN_LOOP_TICKS) -> list[Observation]:
    """The first ``ticks`` observations of a closed-loop peek episode in hallway-50, seed 0."""
    planner = PeekPassPlanner(name="peek")
    backend = SimBackend(make_scenario(OPEN_LOOP_SCENARIO, seed=0))
    out: list[Observation] = []
    with backend:
        while len(out) < ticks and not backend.done:
            obs = backend.observe()
            out.append(obs)
            backend.send(planner.plan(obs).command)
            backend.advance(0.1)
    return out


def episode_metrics(raw: bool = False) -> dict[str, dict[str, Any]]:
    """Deterministic metrics of the twelve golden episodes, keyed ``planner/scenario``: the shipped
    stack (planner + governor), or the planner alone with ``raw``."""
    out: dict[str, dict[str, Any]] = {}
    for scenario in EPISODE_SCENARIOS:
        for planner in EPISODE_PLANNERS:
            result = run_episode(scenario, planner, seed=0, raw=raw)
            # Through JSON, as ``peekpass run --json`` prints them.
            out[f"{planner}/{scenario}"] = json.loads(json.dumps(result.deterministic_metrics, sort_keys=True))
    return out


def dispatch_is_pinned() -> bool:
    """Whether this process started under ``PINNED_DISPATCH``."""
    return all(os.environ.get(name) == value for name, value in PINNED_DISPATCH.items())


def pinned_episode_metrics(raw: bool = False) -> dict[str, dict[str, Any]]:
    """``episode_metrics`` under ``PINNED_DISPATCH``: here if this process runs under it, else in a
    child process that does (numpy and OpenBLAS read it only when they load)."""
    if dispatch_is_pinned():
        return episode_metrics(raw)
    code = f"import json, sys; from experiments.golden import episode_metrics; json.dump(episode_metrics({raw!r}), sys.stdout)"
    done = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **PINNED_DISPATCH},
        capture_output=True,
        text=True,
        timeout=EPISODES_TIMEOUT_S,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"the golden episodes' child process exited {done.returncode}: {done.stderr.strip()[-2000:]}")
    metrics: dict[str, dict[str, Any]] = json.loads(done.stdout)
    return metrics


@dataclass(frozen=True)
class OpenLoop:
    """The peek planner on the recorded observations.

    Attributes:
        terms: term name -> ``(ticks, N)`` weighted value per candidate (NaN where
            a tick had fewer candidates or stopped before scoring).
        commands: ``(ticks, 2)`` chosen ``(v, omega)``.
    """

    terms: dict[str, np.ndarray]
    commands: np.ndarray


def open_loop(observations: list[Observation]) -> OpenLoop:
    """Run a fresh peek planner over ``observations`` in order."""
    planner = PeekPassPlanner(name="peek")
    rows: list[dict[str, np.ndarray]] = []
    commands = np.zeros((len(observations), 2))
    for i, obs in enumerate(observations):
        result = planner.plan(obs)
        commands[i] = (result.command.v_mps, result.command.omega_radps)
        rows.append({k: np.asarray(v, dtype=float) for k, v in planner.last_terms.items()})
    names = sorted({k for row in rows for k in row})
    width = max((len(v) for row in rows for v in row.values()), default=0)
    terms = {}
    for name in names:
        grid = np.full((len(rows), width), np.nan)
        for i, row in enumerate(rows):
            if name in row:
                grid[i, : len(row[name])] = row[name]
        terms[name] = grid
    return OpenLoop(terms=terms, commands=commands)


def record(directory: Path = DEFAULT_DIR, raw: bool = False) -> None:
    """Write the whole golden set into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    observations = record_observations()
    # mtime=0: the same observations give the same bytes (no timestamp in the gzip header).
    with gzip.GzipFile(directory / OBSERVATIONS_FILE, "wb", mtime=0) as fh:
        pickle.dump([observation_to_plain(o) for o in observations], fh, protocol=4)
    loop = open_loop(observations)
    arrays: dict[str, Any] = {f"term_{k}": v for k, v in loop.terms.items()}
    np.savez_compressed(directory / OPEN_LOOP_FILE, commands=loop.commands, **arrays)
    (directory / EPISODES_FILE).write_text(json.dumps(pinned_episode_metrics(raw), indent=1, sort_keys=True) + "\n")


# -- checking ---------------------------------------------------------------------
def load_observations(directory: Path = DEFAULT_DIR) -> list[Observation]:
    with gzip.open(directory / OBSERVATIONS_FILE, "rb") as fh:
        plain = pickle.load(fh)
    return [observation_from_plain(d) for d in plain]


def load_open_loop(directory: Path = DEFAULT_DIR) -> OpenLoop:
    with np.load(directory / OPEN_LOOP_FILE) as data:
        terms = {k.removeprefix("term_"): data[k] for k in data.files if k.startswith("term_")}
        return OpenLoop(terms=terms, commands=data["commands"])


def compare_open_loop(expected: OpenLoop, actual: OpenLoop, rtol: float = RTOL) -> list[str]:
    """Differences between two open-loop runs, one line each (empty: they agree)."""
    problems: list[str] = []
    if set(expected.terms) != set(actual.terms):
        problems.append(f"term names differ: recorded {sorted(expected.terms)}, now {sorted(actual.terms)}")
    for name in sorted(set(expected.terms) & set(actual.terms)):
        a, b = expected.terms[name], actual.terms[name]
        if a.shape != b.shape:
            problems.append(f"term {name}: shape {a.shape} recorded, {b.shape} now")
            continue
        same_nan = np.isnan(a) == np.isnan(b)
        close = np.isclose(a, b, rtol=rtol, atol=0.0) | (np.isnan(a) & np.isnan(b))
        bad = ~(same_nan & close)
        if bad.any():
            tick, cand = np.argwhere(bad)[0]
            problems.append(
                f"term {name}: {int(bad.sum())} values differ beyond {rtol:g} relative "
                f"(first at tick {tick}, candidate {cand}: {a[tick, cand]!r} vs {b[tick, cand]!r})"
            )
    if expected.commands.shape != actual.commands.shape or not np.array_equal(expected.commands, actual.commands):
        diff: list[int] = []
        if expected.commands.shape == actual.commands.shape:
            diff = [int(i) for i in np.flatnonzero(np.any(expected.commands != actual.commands, axis=-1))]
        problems.append(f"chosen commands differ at ticks {diff[:10]}")
    return problems


def compare_episodes(expected: dict[str, dict[str, Any]], actual: dict[str, dict[str, Any]]) -> list[str]:
    """Episodes whose metrics are not identical, one line each."""
    problems = []
    for key in sorted(set(expected) | set(actual)):
        a, b = expected.get(key), actual.get(key)
        if a != b:
            changed = sorted(k for k in set(a or {}) | set(b or {}) if (a or {}).get(k) != (b or {}).get(k))
            problems.append(f"episode {key}: {', '.join(changed) or 'missing'} differ")
    return problems


def check(directory: Path = DEFAULT_DIR, episodes: bool = True, raw: bool = False) -> list[str]:
    """Everything that no longer matches the golden set in ``directory``."""
    problems = compare_open_loop(load_open_loop(directory), open_loop(load_observations(directory)))
    if episodes:
        recorded = json.loads((directory / EPISODES_FILE).read_text())
        problems += compare_episodes(recorded, pinned_episode_metrics(raw))
    return problems


@dataclass(frozen=True)
class Sensitivity:
    """How far a planner's commands move when its input moves by ``nudge_m``.

    Attributes:
        ticks: observations re-planned (in order, the planner keeping its state).
        nudge_m: shift of the robot's x on every observation [m].
        max_dv_mps: largest change of the commanded speed [m/s].
        max_domega_radps: largest change of the commanded turn rate [rad/s].
        ticks_moved: ticks whose command moved by more than 1e-6.
    """

    ticks: int
    nudge_m: float
    max_dv_mps: float
    max_domega_radps: float
    ticks_moved: int


def sensitivity(planner: str, observations: list[Observation], nudge_m: float = 1e-12) -> Sensitivity:
    """Re-plan ``observations`` twice, as recorded and with the robot nudged by ``nudge_m``."""
    runs = []
    for shift in (0.0, nudge_m):
        p = make_planner(planner)
        cmds = [p.plan(replace(o, robot=replace(o.robot, x_m=o.robot.x_m + shift))).command for o in observations]
        runs.append(np.array([(c.v_mps, c.omega_radps) for c in cmds]))
    diff = np.abs(runs[0] - runs[1])
    return Sensitivity(
        ticks=len(observations),
        nudge_m=nudge_m,
        max_dv_mps=float(diff[:, 0].max()),
        max_domega_radps=float(diff[:, 1].max()),
        ticks_moved=int((diff.max(axis=1) > 1e-6).sum()),
    )


def cli_golden(args: argparse.Namespace) -> int:
    """``peekpass golden record|check|sensitivity [--dir DIR] [--planner NAME]``."""
    directory = Path(args.dir) if args.dir else DEFAULT_DIR
    if args.action == "sensitivity":
        s = sensitivity(args.planner, load_observations(directory))
        print(f"{args.planner}: robot nudged {s.nudge_m:g} m on {s.ticks} recorded ticks: commands moved by up to "
              f"{s.max_dv_mps:.3g} m/s and {s.max_domega_radps:.3g} rad/s; {s.ticks_moved} ticks moved by > 1e-6")
        return 0
    raw = bool(getattr(args, "raw", False))
    stack = "raw" if raw else "shipped"
    if args.action == "record":
        record(directory, raw)
        print(f"golden set written to {directory} ({stack} stack)")
        return 0
    problems = check(directory, raw=raw)
    for line in problems:
        print(line)
    print(f"golden set ({stack} stack): " + ("matches" if not problems else f"{len(problems)} differences"))
    return 0 if not problems else 1
