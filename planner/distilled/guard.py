"""The ``distilled`` planner's guard: the chosen first primitive's subtree, scored as ``peek`` scores.

The guard builds the tick context (map, prediction, Psi) for the subtree of
the policy's first primitive only, sums every critic over it exactly as
``peek`` does, takes the cheapest continuation and checks its risk terms
(static p_coll^0, observed-human p_coll, contact, unseen-space rho) against
the caps stored with the weights (``planner.distilled.policy.GuardCaps``).
On the fast path the context takes the guard's approximations
(``TickContext.guard_approximations``: the compiled Psi draw and pair search).
Each refusal is a list of reasons; the planner (``planner.distilled.planner``)
then lets the full peek planner decide the tick.
"""

from __future__ import annotations

import time

import numpy as np

from planner.config import PlannerParams
from planner.critics.observed_humans import observed_human_risk
from planner.critics.visibility_rho import unseen_psi
from planner.distilled.policy import GuardCaps, class_count
from planner.fast import base as kernels
from planner.peek_pass import PeekPassPlanner
from planner.state import Maneuver, Observation, PlanResult

__all__ = ["DEFER_LABELS", "STALL_SPEED_MPS", "refusals_before_scoring", "score_subtree", "wrong_way"]

#: Below this speed a speed-0 choice is a stall, not a choice the guard can accept [m/s].
STALL_SPEED_MPS = 0.05
#: Ticks whose label head says one of these are decided by peek; the policy drives the rest.
#: Empty: the policy decides every tick the caps allow. Chosen on tuning seeds as the narrowest
#: set that met the label goals (docs/RESULTS.md, "Distilled planner"); was FOLLOW/PEEK/PASS/MERGE.
DEFER_LABELS: frozenset[Maneuver] = frozenset({Maneuver.PASS})


def wrong_way(obs: Observation) -> bool:
    """The goal lies behind the robot: more than 90 degrees off its heading."""
    assert obs.goal_W is not None
    robot = obs.robot
    dx, dy = float(obs.goal_W[0]) - robot.x_m, float(obs.goal_W[1]) - robot.y_m
    return dx * np.cos(robot.theta_rad) + dy * np.sin(robot.theta_rad) < 0.0


def refusals_before_scoring(obs: Observation, params: PlannerParams, choice: int) -> list[str]:
    """Why the policy's class ``choice`` is refused before any scoring (empty: score its subtree)."""
    if choice >= class_count(params):
        return ["the policy was trained for other primitive levels"]
    if choice < params.first_turn_levels and abs(obs.robot.v_mps) < STALL_SPEED_MPS:
        # A speed-0 choice at rest is always within the caps, and repeated it never moves the
        # robot again (seen in demo-oncoming, seed 0, after a merge): peek decides these ticks.
        return ["stall (a speed-0 primitive with the robot at rest)"]
    return []


def score_subtree(
    planner: PeekPassPlanner, obs: Observation, params: PlannerParams, rows: np.ndarray, caps: GuardCaps
) -> tuple[PlanResult | list[str], dict[str, float]]:
    """The plan of the candidates ``rows`` of ``planner``'s library, or the caps it exceeds.

    Args:
        planner: the planner whose critics score the subtree (its ``last_terms`` are set on a plan).
        obs: the tick's observation.
        params: the tick's parameters.
        rows: the subtree's rows in the tick's library.
        caps: the risk caps.

    Returns:
        ``(plan or reasons, stage times)``: the stage times [ms] of the context (map,
        prediction), the Psi and the critics.
    """
    t0 = time.perf_counter()
    ctx = planner.build_context(obs, params, rows=rows, guard_approximations=kernels.compiled())
    t1 = time.perf_counter()
    ctx.shared(unseen_psi)  # memoised: the rho critic scores these
    t2 = time.perf_counter()
    terms = {critic.name: critic.score(ctx) for critic in planner.critics}
    total = sum(terms.values(), np.zeros(ctx.size))
    stage_ms = {
        "distilled_context_ms": (t1 - t0) * 1e3,
        "distilled_psi_ms": (t2 - t1) * 1e3,
        "distilled_critics_ms": (time.perf_counter() - t2) * 1e3,
    }
    feasible = ctx.feasible(total)
    if not feasible.any():
        if ctx.failsafe is not None and bool((ctx.p_static < 1.0).any()):
            return ["fail-safe (no continuation is admissible)"], stage_ms
        return ["p_static (every continuation hits a wall)"], stage_ms
    best = int(np.argmin(np.where(feasible, total, np.inf)))
    humans = ctx.shared(observed_human_risk)
    risk = {
        "p_static": float(ctx.p_static[best]),
        "p_human": float(humans.p_coll[best]),
        "p_contact": float(humans.p_contact[best]),
    }
    for critic in planner.critics:
        risk.update(critic.extras(ctx, best))
    over = caps.exceeded(risk)
    if over:
        return over, stage_ms
    planner.last_terms = {**terms, "total": total}
    return planner._pick(obs, ctx, terms, total), stage_ms
