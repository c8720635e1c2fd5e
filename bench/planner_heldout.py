"""Held-out scenes for ``peekpass bench planner --planner distilled``: the whole distilled tick where it matters.

The standard bench scene (a 20-human hallway behind a slow walker) is one the
distilled planner of issue 21 hands to peek on every tick (its label head says
FOLLOW, and peek's own choice there is above the guard's p_human cap), so its
whole-tick p50 there is a peek tick. This module times the planners on the
observations of the scenarios the policy is meant for, on seeds no training or
tuning saw (the protocol of docs/DESIGN.md §4: seeds from 1000 up):

1. record: run ``peek`` for ``HELDOUT_TIME_S`` on each of ``HELDOUT_SCENARIOS``
   and seeds ``1000 .. 1000 + seeds - 1`` (``experiments.episode.run_episode``;
   short, bounded and seeded), keeping every observation it planned on;
2. replay those very observations, episode by episode and tick by tick, to the
   shipped ``distilled`` planner (with its deferral of FOLLOW/PEEK/PASS/MERGE
   ticks), to the guard alone (no deferral) and to ``peek``, interleaved so a
   busy machine slows all three alike; peek's search stage (every critic over
   every candidate) is timed apart for the policy's speed-up.

Replaying peek's observations is open-loop for the distilled planners: they see
the states peek's choices led to, not their own (the closed-loop comparison is
``training.distilled_eval``'s).

Reported per planner: whole tick p50/p95 [ms, wall clock], fallback rate, the
p50 of the ticks the guard accepted, and the reasons the guard refused.
``meets_tick_p50_target`` is the shipped planner's whole tick p50, fallbacks
included.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any

import numpy as np

from experiments.episode import run_episode
from planner.critics.visibility_rho import unseen_psi
from planner.registry import make_planner
from planner.state import Observation, PlanResult

#: The occlusion and hallway scenarios replayed (walker ahead, hidden oncoming walkers, doors).
HELDOUT_SCENARIOS = ("hallway-50", "occluded-oncoming", "doorways")
#: First held-out seed (docs/DESIGN.md §4: tuning used seeds below 1000).
HELDOUT_FIRST_SEED = 1000
#: Seeds per scenario.
HELDOUT_SEEDS = 2
#: Simulated time recorded per episode [s].
HELDOUT_TIME_S = 5.0
#: Whole-tick p50 target of the ``distilled`` planner (issue 21) [ms].
TARGET_TICK_P50_MS = 2.0


def record(seeds: int = HELDOUT_SEEDS, time_s: float = HELDOUT_TIME_S) -> list[tuple[str, int, list[Observation]]]:
    """``(scenario, seed, observations)`` of peek's short episodes on the held-out seeds."""
    episodes = []
    for scenario in HELDOUT_SCENARIOS:
        for seed in range(HELDOUT_FIRST_SEED, HELDOUT_FIRST_SEED + seeds):
            seen: list[Observation] = []

            def keep(_backend: Any, _planner: Any, obs: Observation, _result: Any, _decision: Any,
                     seen: list[Observation] = seen) -> None:
                seen.append(obs)

            run_episode(scenario, "peek", seed=seed, max_time_s=time_s, panic=False, on_tick=keep)
            episodes.append((scenario, seed, seen))
    return episodes


def peek_stages(peek: Any, obs: Observation) -> dict[str, float]:
    """Wall time [ms] of peek's stages on ``obs``: context (rollouts, map, prediction), Psi, search."""
    t0 = time.perf_counter()
    ctx = peek.build_context(obs)
    t1 = time.perf_counter()
    ctx.shared(unseen_psi)
    t2 = time.perf_counter()
    total = sum((critic.score(ctx) for critic in peek.critics), np.zeros(ctx.size))
    int(np.argmin(np.where(ctx.p_static < 1.0, total, np.inf)))
    t3 = time.perf_counter()
    return {"peek_context_ms": (t1 - t0) * 1e3, "peek_psi_ms": (t2 - t1) * 1e3, "peek_search_ms": (t3 - t2) * 1e3}


def _refusal(result: PlanResult) -> str:
    """Why the guard refused a tick, in words without the numbers (``'accepted'`` when it did not)."""
    if not result.extras.get("distilled_fallback"):
        return "accepted"
    why = result.reason.split("distilled guard: ", 1)[-1].removesuffix("; full planner")
    return why


def _p(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 3) if values else None


def _summary(ticks_ms: list[float], results: list[PlanResult]) -> dict[str, Any]:
    fallback = [bool(r.extras.get("distilled_fallback")) for r in results]
    accepted = [t for t, f in zip(ticks_ms, fallback, strict=True) if not f]
    stages = ("distilled_policy_ms", "distilled_context_ms", "distilled_psi_ms", "distilled_critics_ms")
    return {
        "tick_ms_p50": _p(ticks_ms, 50),
        "tick_ms_p95": _p(ticks_ms, 95),
        "fallback_rate": round(float(np.mean(fallback)), 4) if fallback else 0.0,
        "guarded_ticks": len(accepted),
        "guarded_tick_ms_p50": _p(accepted, 50),
        # The accepted ticks' stages: policy, the guard's context (rollouts, map, prediction), Psi, critics.
        "guarded_stage_ms_p50": {
            key.removeprefix("distilled_"): _p([float(r.extras[key]) for r, f in zip(results, fallback, strict=True)
                                                if not f and key in r.extras], 50)
            for key in stages
        },
        "refusals": dict(Counter(_refusal(r) for r in results if r.extras.get("distilled_fallback")).most_common()),
        "meets_tick_p50_target": bool(ticks_ms and np.percentile(ticks_ms, 50) <= TARGET_TICK_P50_MS),
    }


def run(seeds: int = HELDOUT_SEEDS, time_s: float = HELDOUT_TIME_S) -> dict[str, Any]:
    """The held-out section of the distilled report (see the module docstring)."""
    t_record = time.perf_counter()
    episodes = record(seeds, time_s)
    record_s = time.perf_counter() - t_record
    shipped, alone, peek = make_planner("distilled"), make_planner("distilled"), make_planner("peek")
    alone.defer_labels = frozenset()  # type: ignore[attr-defined]
    timed: dict[str, list[float]] = {"distilled": [], "guard_only": [], "peek": []}
    results: dict[str, list[PlanResult]] = {"distilled": [], "guard_only": []}
    policy_ms: list[float] = []
    search_ms: list[float] = []
    for _, _, observations in episodes:
        for planner in (shipped, alone, peek):
            planner.reset()
        for obs in observations:
            for key, planner in (("distilled", shipped), ("guard_only", alone), ("peek", peek)):
                start = time.perf_counter()
                result = planner.plan(obs)
                timed[key].append((time.perf_counter() - start) * 1e3)
                if key in results:
                    results[key].append(result)
            policy_ms.append(float(results["distilled"][-1].extras.get("distilled_policy_ms", np.nan)))
            search_ms.append(peek_stages(peek, obs)["peek_search_ms"])
    policy, search = _p(policy_ms, 50), _p(search_ms, 50)
    return {
        "scenarios": list(HELDOUT_SCENARIOS),
        "seeds": list(range(HELDOUT_FIRST_SEED, HELDOUT_FIRST_SEED + seeds)),
        "episode_time_s": time_s,
        "episodes": len(episodes),
        "observations": sum(len(obs) for _, _, obs in episodes),
        "record_s": round(record_s, 2),
        "distilled": _summary(timed["distilled"], results["distilled"]),
        "guard_only": _summary(timed["guard_only"], results["guard_only"]),
        "peek_tick_ms_p50": _p(timed["peek"], 50),
        "peek_tick_ms_p95": _p(timed["peek"], 95),
        "policy_ms_p50": policy,
        "peek_search_ms_p50": search,
        "policy_speedup_vs_peek_search": round(search / policy, 1) if policy and search else None,
        "target_tick_ms_p50": TARGET_TICK_P50_MS,
        "meets_tick_p50_target": bool(timed["distilled"] and np.percentile(timed["distilled"], 50) <= TARGET_TICK_P50_MS),
    }
