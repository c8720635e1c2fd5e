"""``peekpass bench planner``: tick time of a planner on a standard hallway scene.

The scene exercises the peek-and-pass planner of Sharma & How ("Look Before
You Leap", §IV) at the issue's standard size: a 3 m hallway, the robot at
2 m/s behind a slow walker, 20 tracked humans walking both ways within the
local window, 20 prediction samples each, 256 hypothetical humans, a 3 s
horizon at 0.1 s and the 0.05 m costmap window. Each repeat nudges the scene
(time, humans' positions) so sampling differs between ticks. Reports the
p50/p95 tick time (wall clock, and the process's CPU time, which is less
disturbed by other work on a shared machine) and candidate-sample
evaluations per second (candidates x (human samples + Psi samples) / tick).
For ``peek`` the planner it replaced (``peek-frontier``, the frontier-only
rho) is timed in the same run on the same scenes, tick for tick. The numpy
reference path of the same planner (``planner.fast.base.backend("numpy")``)
is timed tick for tick too, and the report gives the fast path's speedup over
it and the median CPU time of each stage of the tick (``stage_cpu_ms_p50``); with the
fail-safe on (``planner.failsafe``), the travel-time field and the admissibility test
get their own p50/p95 rows (``failsafe_field_cpu_ms_*``, ``failsafe_check_cpu_ms_*``, and
both per tick ``failsafe_total_cpu_ms_*``),
the median count of admissible candidates and the ticks that ran the stored contingency; the
standard scene admits none, so ``scored_cpu_ms_*`` time the same planner alone on the same scenes
at 0.5 m/s, over the ticks whose critics scored some candidate.
``--scaling`` instead sweeps candidates, humans and Psi samples
(``bench.planner_scaling``). For ``distilled`` the reference is ``peek``, timed stage by stage (context: rollouts,
map and prediction; Psi; search: every critic over every candidate), beside the
distilled planner's own stages (policy: features and forward pass; the guard's
context, Psi and critics over the chosen subtree) and its fallback rate. The
standard scene is one the shipped distilled planner defers to peek on every
tick, so the same run adds ``heldout``: the three planners (distilled, the
guard alone, peek) replayed on peek's observations of short held-out episodes
of the occlusion and hallway scenarios (``bench.planner_heldout``; sized by
``--heldout-seeds`` and ``--heldout-time``).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from bench import planner_heldout, planner_scaling
from bench.planner_heldout import peek_stages
from bench.scenes import DEFAULT_HUMANS, SCORED_SPEED_MPS, standard_scene
from experiments.errors import UsageError
from planner.fast import base as kernels
from planner.registry import UnknownPlannerError, make_planner, uses_predictor
from planner.state import Observation

#: Humans in the standard scene.
#: Timed ticks after the warm-up.
DEFAULT_REPEATS = 200
WARMUP = 5
#: p95 tick-time targets [ms]: the paper's planner (issue 20: 20 Hz with margin) and the 10 Hz loop's budget.
TARGET_P95_MS = {"peek": 5.0, "nopeek": 20.0, "peek-frontier": 20.0}
#: Planners timed in the same run as another, tick for tick on the same scenes: the term they replaced.
REFERENCE = {"peek": "peek-frontier", "distilled": "peek"}
#: Whole-tick p50 target of the ``distilled`` planner (issue 21) [ms].
DISTILLED_TARGET_P50_MS = 2.0
#: The ``distilled`` policy's decision must be at least this many times faster than peek's search.
DISTILLED_TARGET_SPEEDUP = 10.0
LOOP_BUDGET_P95_MS = 50.0
#: p95 goal of the fail-safe's two stages together, the travel-time field and the test (issue 34) [ms].
FAILSAFE_TARGET_P95_MS = 1.0


def run(args: argparse.Namespace) -> int:
    """Time ``--repeats`` ticks of ``--planner`` (default ``peek``) with ``--predictor``; print a table or ``--json``.

    On one BLAS thread (as the control loop's tick should run): OpenBLAS's own threads only
    pay for matrices larger than the standard scene's, and on a busy 2-core machine they
    slowed the 4096-candidate point of ``--scaling`` about fourfold.
    """
    with threadpool_limits(limits=1, user_api="blas"):
        if getattr(args, "scaling", False):
            return _run_scaling(args)
        return _run_standard(args)


def _run_standard(args: argparse.Namespace) -> int:
    name = args.planner or "peek"
    predictor = getattr(args, "predictor", None)
    humans = DEFAULT_HUMANS if args.humans is None else int(args.humans)
    repeats = DEFAULT_REPEATS if args.repeats is None else int(args.repeats)
    if humans < 1 or repeats < 1:
        raise UsageError("--humans and --repeats must be >= 1")
    if predictor is not None and not uses_predictor(name):
        raise UsageError(f"planner {name!r} takes no predictor")
    heldout_seeds = getattr(args, "heldout_seeds", None)
    heldout_time_s = getattr(args, "heldout_time", None)
    if (heldout_seeds is not None or heldout_time_s is not None) and name != "distilled":
        raise UsageError("--heldout-seeds/--heldout-time size the distilled planner's held-out section")
    heldout_seeds = planner_heldout.HELDOUT_SEEDS if heldout_seeds is None else int(heldout_seeds)
    heldout_time_s = planner_heldout.HELDOUT_TIME_S if heldout_time_s is None else float(heldout_time_s)
    if heldout_seeds < 1 or not heldout_time_s > 0:
        raise UsageError("--heldout-seeds must be >= 1 and --heldout-time > 0")
    try:
        planner = make_planner(name) if predictor is None else make_planner(name, predictor=predictor)
        reference = None
        if name in REFERENCE:
            ref_name = REFERENCE[name]
            reference = make_planner(ref_name) if predictor is None else make_planner(ref_name, predictor=predictor)
    except UnknownPlannerError as exc:
        raise UsageError(str(exc)) from None
    reference_cpu_ms: list[float] = []
    # The same planner without the fail-safe, tick for tick: what the test costs, and the tick
    # when every candidate is scored (the standard scene admits none: see _failsafe_report).
    off_planner = None
    if uses_predictor(name):
        off_planner = make_planner(name, failsafe=0) if predictor is None else make_planner(name, predictor=predictor, failsafe=0)
    off_cpu_ms: list[float] = []
    numpy_planner = make_planner(name) if predictor is None else make_planner(name, predictor=predictor)
    numpy_cpu_ms: list[float] = []
    stages: dict[str, list[float]] = {}
    distilled_stages: dict[str, list[float]] = {}
    # The guard alone: the shipped planner defers FOLLOW/PEEK/PASS/MERGE ticks to peek, and the
    # standard scene (behind a slow walker) is a FOLLOW scene, so time the guard without deferral too.
    guard_only = make_planner("distilled") if name == "distilled" else None
    if guard_only is not None:
        guard_only.defer_labels = frozenset()  # type: ignore[attr-defined]
    rng = np.random.default_rng(0)
    scenes = [standard_scene(humans, rng, 0.1 * k) for k in range(8)]
    ticks_ms: list[float] = []
    cpu_ms: list[float] = []
    evaluations: list[float] = []
    feasible = 0
    candidates = psi = samples = steps = 0
    failsafe_admissible: list[float] = []
    failsafe_contingency = 0
    for k in tqdm(range(WARMUP + repeats), desc=f"bench planner {name}", disable=args.json, leave=False):
        scene = scenes[k % len(scenes)]
        obs = Observation(**{**scene.__dict__, "time_s": 0.1 * k})
        start, cpu_start = time.perf_counter(), time.process_time()
        result = planner.plan(obs)
        elapsed = (time.perf_counter() - start) * 1000.0
        cpu = (time.process_time() - cpu_start) * 1000.0
        stage_ms = dict(getattr(planner, "last_stage_ms", {}))
        if reference is not None:
            ref_start = time.process_time()
            reference.plan(obs)
            if k >= WARMUP:
                reference_cpu_ms.append((time.process_time() - ref_start) * 1000.0)
                if guard_only is not None:
                    t_guard = time.perf_counter()
                    alone = guard_only.plan(obs)
                    alone_ms = {"guard_only_tick_ms": (time.perf_counter() - t_guard) * 1e3}
                    alone_ms.update({f"guard_only_{k}": v for k, v in _distilled_stages(alone.extras).items()})
                    both = {**peek_stages(reference, obs), **_distilled_stages(result.extras), **alone_ms}
                    for key, value in both.items():
                        distilled_stages.setdefault(key, []).append(value)
        if off_planner is not None:
            off_start = time.process_time()
            off_planner.plan(obs)
            if k >= WARMUP:
                off_cpu_ms.append((time.process_time() - off_start) * 1000.0)
        with kernels.backend("numpy"):
            ref_start = time.process_time()
            numpy_planner.plan(obs)
            if k >= WARMUP:
                numpy_cpu_ms.append((time.process_time() - ref_start) * 1000.0)
        if result.reason and result.chosen is None and not result.extras.get("failsafe_contingency"):
            raise UsageError(f"planner stopped on the benchmark scene: {result.reason}")
        if predictor is not None and getattr(planner, "predictor_name", predictor) != predictor:
            raise UsageError(f"predictor {predictor!r} did not run: {result.reason or 'fell back'}")
        if k < WARMUP:
            continue
        ticks_ms.append(elapsed)
        cpu_ms.append(cpu)
        for stage, value in stage_ms.items():
            stages.setdefault(stage, []).append(value)
        if "failsafe_admissible" in result.extras:
            failsafe_admissible.append(result.extras["failsafe_admissible"])
            failsafe_contingency += int(result.extras["failsafe_contingency"])
        candidates = int(result.extras.get("n_candidates", 0))
        feasible = int(result.extras.get("n_feasible", 0))
        psi = 0 if result.psi_W is None else int(result.psi_W.shape[0])
        samples = 0 if result.predicted_W is None else int(np.prod(result.predicted_W.shape[:2]))
        steps = 0 if result.chosen is None else int(result.chosen.states.shape[0] - 1)
        evaluations.append(candidates * (samples + psi) / (elapsed / 1000.0))
    arr = np.array(ticks_ms)
    report = {
        "planner": name,
        "predictor": str(getattr(planner, "predictor_name", "")) or None,
        "humans": humans,
        "repeats": repeats,
        "candidates": candidates,
        "candidates_clear_of_walls": feasible,
        "human_samples": samples,
        "psi_samples": psi,
        "horizon_steps": steps,
        "tick_ms_p50": round(float(np.percentile(arr, 50)), 3),
        "tick_ms_p95": round(float(np.percentile(arr, 95)), 3),
        "tick_ms_max": round(float(arr.max()), 3),
        "cpu_ms_p50": round(float(np.percentile(cpu_ms, 50)), 3),
        "cpu_ms_p95": round(float(np.percentile(cpu_ms, 95)), 3),
        "candidate_sample_evals_per_s": round(float(np.median(evaluations)), 1),
        **(
            {
                "reference_planner": REFERENCE[name],
                "reference_cpu_ms_p50": round(float(np.percentile(reference_cpu_ms, 50)), 3),
                "reference_cpu_ms_p95": round(float(np.percentile(reference_cpu_ms, 95)), 3),
            }
            if reference_cpu_ms
            else {}
        ),
        "numpy_reference_cpu_ms_p50": round(float(np.percentile(numpy_cpu_ms, 50)), 3),
        "numpy_reference_cpu_ms_p95": round(float(np.percentile(numpy_cpu_ms, 95)), 3),
        "speedup_over_numpy_reference_p50": round(
            float(np.percentile(numpy_cpu_ms, 50)) / max(float(np.percentile(cpu_ms, 50)), 1e-9), 2
        ),
        "stage_cpu_ms_p50": {stage: round(float(np.median(v)), 3) for stage, v in stages.items()},
        **_failsafe_report(stages, failsafe_admissible, failsafe_contingency, off_cpu_ms),
        **(_scored_report(planner, humans, repeats, args.json) if failsafe_admissible else {}),
        **(_distilled_report(distilled_stages, arr) if name == "distilled" else {}),
        **({"heldout": planner_heldout.run(heldout_seeds, heldout_time_s)} if name == "distilled" else {}),
        "pair_kernels": kernels.BACKEND,
        "target_p95_ms": TARGET_P95_MS.get(name, LOOP_BUDGET_P95_MS),
        "meets_target": bool(
            np.percentile(arr, 95) <= TARGET_P95_MS.get(name, LOOP_BUDGET_P95_MS)
        ),
        "machine": f"{platform.machine()}, {_cpu_count()} cores, python {platform.python_version()}",
    }
    if args.json:
        print(json.dumps(report))
    else:
        width = max(len(k) for k in report)
        for key, value in report.items():
            print(f"{key:<{width}}  {value}")
    return 0


def _failsafe_report(
    stages: dict[str, list[float]], admissible: list[float], contingency_ticks: int, off_cpu_ms: list[float]
) -> dict[str, Any]:
    """The fail-safe's own rows: CPU time of the travel-time field and of the admissibility
    test (p50/p95 each, and of the two together per tick: issue 34's goal is p95 <= 1 ms for
    both), the median count of admissible
    candidates, the ticks that ran the stored contingency, and the same planner's tick CPU
    time with ``failsafe=0`` on the same scenes (empty when the fail-safe is off).

    In the standard scene (2 m/s, 2 m behind a walker) no candidate is admissible: nothing
    stops before someone hidden behind the walker could reach the robot. The planner then
    runs its stored contingency and the critics score no candidate, so its tick is cheaper
    than with ``failsafe=0``; the worst tick is about ``failsafe_off`` plus both stages.
    """
    if not admissible:
        return {}
    out: dict[str, Any] = {}
    if off_cpu_ms:
        out["failsafe_off_cpu_ms_p50"] = round(float(np.percentile(off_cpu_ms, 50)), 3)
        out["failsafe_off_cpu_ms_p95"] = round(float(np.percentile(off_cpu_ms, 95)), 3)
    for stage in ("failsafe_field", "failsafe_check"):
        values = np.asarray(stages.get(stage, [np.nan]), dtype=float)
        out[f"{stage}_cpu_ms_p50"] = round(float(np.percentile(values, 50)), 3)
        out[f"{stage}_cpu_ms_p95"] = round(float(np.percentile(values, 95)), 3)
    # Both stages of each tick together (issue 34's goal: p95 <= 1 ms for the two).
    field, check = stages.get("failsafe_field", []), stages.get("failsafe_check", [])
    both = np.asarray(field, dtype=float) + np.asarray(check, dtype=float) if len(field) == len(check) else np.array([np.nan])
    out["failsafe_total_cpu_ms_p50"] = round(float(np.percentile(both, 50)), 3)
    out["failsafe_total_cpu_ms_p95"] = round(float(np.percentile(both, 95)), 3)
    out["failsafe_target_p95_ms"] = FAILSAFE_TARGET_P95_MS
    out["failsafe_admissible_p50"] = float(np.median(admissible))
    out["failsafe_contingency_ticks"] = contingency_ticks
    return out


def _scored_report(planner: Any, humans: int, repeats: int, quiet: bool) -> dict[str, Any]:
    """The same planner's tick when the fail-safe admits candidates and the critics score them.

    The standard scene admits none (see ``_failsafe_report``), so its ticks are the stored
    contingency's. This times ``repeats`` more ticks of ``planner`` alone on the same eight
    scenes with the robot at ``bench.scenes.SCORED_SPEED_MPS`` (0.5 m/s), and reports the CPU
    time of the ticks that scored some candidate (``scored_cpu_ms_*``), their count and their
    median count of candidates scored (clear of walls and admissible).
    """
    rng = np.random.default_rng(0)
    scenes = [standard_scene(humans, rng, 0.1 * k, speed_mps=SCORED_SPEED_MPS) for k in range(8)]
    cpu_ms: list[float] = []
    scored: list[float] = []
    for k in tqdm(range(WARMUP + repeats), desc="bench planner, scored scenes", disable=quiet, leave=False):
        obs = Observation(**{**scenes[k % len(scenes)].__dict__, "time_s": 0.1 * k})
        cpu_start = time.process_time()
        result = planner.plan(obs)
        cpu = (time.process_time() - cpu_start) * 1000.0
        feasible = int(result.extras.get("n_feasible", 0))
        if k >= WARMUP and feasible > 0:
            cpu_ms.append(cpu)
            scored.append(feasible)
    if not cpu_ms:
        return {"scored_ticks": 0}
    return {
        "scored_robot_speed_mps": SCORED_SPEED_MPS,
        "scored_ticks": len(cpu_ms),
        "scored_candidates_p50": float(np.median(scored)),
        "scored_cpu_ms_p50": round(float(np.percentile(cpu_ms, 50)), 3),
        "scored_cpu_ms_p95": round(float(np.percentile(cpu_ms, 95)), 3),
    }


def _run_scaling(args: argparse.Namespace) -> int:
    """``--scaling``: the sweep of ``bench.planner_scaling``, as a table or ``--json``, and ``--plot FILE``."""
    if args.planner not in (None, "peek") or getattr(args, "predictor", None) is not None or args.humans is not None:
        raise UsageError("--scaling sweeps the peek planner with cv on its own axes (no --planner/--predictor/--humans)")
    ticks = planner_scaling.TICKS if args.repeats is None else int(args.repeats)
    if ticks < 1:
        raise UsageError("--repeats must be >= 1")
    points = planner_scaling.sweep(ticks=ticks)
    out = {
        **planner_scaling.report(points),
        "ticks_per_point": ticks,
        "pair_kernels": kernels.BACKEND,
        "machine": f"{platform.machine()}, {_cpu_count()} cores, python {platform.python_version()}",
    }
    if getattr(args, "plot", None):
        planner_scaling.plot(points, args.plot)
        out["plot"] = args.plot
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{'axis':<11} {'value':>6} {'cand':>5} {'humans':>6} {'psi':>5} {'tick_cpu_ms':>11}")
    for p in points:
        print(f"{p.axis:<11} {p.value:>6} {p.candidates:>5} {p.humans:>6} {p.psi:>5} {p.cpu_ms_p50:>11.3f}")
    print("growth exponent (log-log slope, upper half):", out["growth_exponent"])
    return 0


def _distilled_stages(extras: dict[str, float]) -> dict[str, float]:
    """The distilled planner's own stage times and fallback flag of one tick (from its extras)."""
    keys = ("distilled_policy_ms", "distilled_fallback", "distilled_context_ms", "distilled_psi_ms", "distilled_critics_ms")
    return {k: float(extras[k]) for k in keys if k in extras}


def _distilled_report(stages: dict[str, list[float]], ticks_ms: np.ndarray) -> dict[str, Any]:
    """p50 of every stage, the policy's speed-up over peek's search, the fallback rate, the targets."""

    def p50(key: str) -> float | None:
        values = stages.get(key)
        return round(float(np.percentile(values, 50)), 4) if values else None

    out: dict[str, Any] = {f"{key}_p50": p50(key) for key in sorted(stages) if not key.endswith("distilled_fallback")}
    fallback = np.asarray(stages.get("distilled_fallback", [0.0]), dtype=float)
    alone = np.asarray(stages.get("guard_only_distilled_fallback", [0.0]), dtype=float)
    alone_ms = np.asarray(stages.get("guard_only_tick_ms", [np.nan]), dtype=float)
    out["guard_only_fallback_rate"] = round(float(alone.mean()), 4)
    out["guard_only_guarded_tick_ms_p50"] = (
        round(float(np.percentile(alone_ms[alone == 0], 50)), 3) if (alone == 0).any() else None
    )
    policy, search = p50("distilled_policy_ms"), p50("peek_search_ms")
    speedup = round(search / policy, 1) if policy and search else None
    out.update(
        {
            "fallback_rate": round(float(fallback.mean()), 4),
            "guarded_tick_ms_p50": round(float(np.percentile(ticks_ms[fallback == 0], 50)), 3) if (fallback == 0).any() else None,
            "policy_speedup_vs_peek_search": speedup,
            "meets_speedup_target": bool(speedup is not None and speedup >= DISTILLED_TARGET_SPEEDUP),
            "target_tick_ms_p50": DISTILLED_TARGET_P50_MS,
            "meets_tick_p50_target": bool(np.percentile(ticks_ms, 50) <= DISTILLED_TARGET_P50_MS),
        }
    )
    return out


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
