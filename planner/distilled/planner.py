"""The ``distilled`` planner: a learned policy picks the first primitive, the risk critics guard it.

Sharma & How, "Look Before You Leap" (§VI) propose imitation learning to make
peek-and-pass fast. Every tick:

1. the policy (``planner.distilled.policy``, an MLP trained by DAgger on the
   ``peek`` planner's choices, ``training.distilled``) reads the robot-centred
   static map and visibility grid, the nearest tracked humans, the goal
   direction, the robot's speed and the planner's memory of the last tick
   (``memory``: executed class, label, the labeller's state), and picks one
   first primitive (a class of the candidate tree's first level);
2. the guard (``planner.distilled.guard``) builds the tick context (map, prediction, Psi) for that first
   primitive's subtree only (its continuations in the peek library: 15 of the
   default 526 candidates), sums every critic over it exactly as ``peek`` does,
   takes the cheapest continuation and checks its risk terms (static p_coll^0,
   observed-human p_coll, contact, unseen-space rho) against caps set on
   tuning seeds (``GuardCaps``, stored with the weights);
3. above any cap, with no continuation clear of walls, when the label head
   names a maneuver of ``DEFER_LABELS``, when the policy picks a speed-0
   primitive with the robot at rest (a stall: always within the caps, and
   repeated it never moves the robot) or again right after a stall, or when the
   goal lies behind the robot (the caps judge risk, not progress), the full
   peek planner decides the tick (the fallback). ``PlanResult.extras`` carries
   ``distilled_fallback`` (0/1 this tick), ``distilled_fallback_rate`` (since
   ``reset``), ``distilled_policy_ms``, ``distilled_guard_ms``, the policy's
   ``distilled_class`` and its auxiliary ``distilled_label`` (index in
   ``planner.distilled.policy.LABELS``), and the guard's stages
   (``distilled_context_ms``: rollouts, map, prediction; ``distilled_psi_ms``;
   ``distilled_critics_ms``).

The guard's map window covers the subtree only (with the reach of a hidden
human as margin, as ``peek``'s does), so its Psi are drawn in that smaller
window: its rho for a candidate is close to, not equal to, peek's. On the fast
path the guard builds its context with ``guard_approximations``: compiled paths
for the Psi draw (``planner.risk.unseen_in_reach`` and the walk of
``planner.fast.risk``: ties between equally near seen cells aimed differently)
and the pair terms (``planner.closest_approach.closest_approach_pruned``:
float64 distances), no
frontier; docs/PLANNER.md ("Distilled planner") lists each and its size. Its
compiled paths are warmed by one synthetic guarded subtree at construction.

The label reported is the labeller's reading of the executed plan, as for
``peek``; the network's own label head is only the auxiliary output above.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner.config import PlannerParams
from planner.critics import CRITICS
from planner.distilled import guard
from planner.distilled.guard import DEFER_LABELS, STALL_SPEED_MPS, wrong_way
from planner.distilled.policy import (
    LABELS,
    NO_MEMORY,
    WEIGHTS_PATH,
    DistilledPolicy,
    PolicyMemory,
    class_count,
    class_targets,
    features,
)
from planner.fast import base as kernels
from planner.peek_pass import PeekPassPlanner
from planner.primitives import OMEGA, Limits, PrimitiveLibrary, V, rollout
from planner.state import Command, Maneuver, Observation, PlanResult, RobotState
from planner.synthetic import Walker, hallway_observation

__all__ = ["DEFER_LABELS", "STALL_SPEED_MPS", "DistilledPlanner", "make_distilled_planner", "plan_class"]

_guard_warm = False

def plan_class(params: PlannerParams, v_max_mps: float, robot: RobotState, chosen_states: np.ndarray) -> int:
    """The first-primitive class whose rollout from ``robot`` matches ``chosen_states`` over the first primitive.

    Args:
        params: the planner parameters of the tick.
        v_max_mps: the tick's top speed [m/s].
        robot: the start state of the tick.
        chosen_states: ``(T+1, 5)`` the chosen candidate's rollout (row 0 is the start).
    """
    v_t, w_t = class_targets(params, v_max_mps)
    per = params.steps_per_primitive
    first = PrimitiveLibrary(v_t[:, None], w_t[:, None], per, params.dt_s)
    states = rollout(first, robot, Limits.from_params(params, v_max_mps), per)
    err = np.abs(states[:, 1:, :2] - chosen_states[None, 1 : per + 1, :2]).sum(axis=(1, 2))
    return int(np.argmin(err))


class DistilledPlanner(PeekPassPlanner):
    """The policy picks, the critics guard, the full peek planner decides when the guard refuses.

    Args:
        policy: the trained policy (default: the shipped weights, ``WEIGHTS_PATH``).
        params: planner parameters (default: ``PlannerParams()``); the fallback uses them too.
        guard: check the caps (False: execute the policy's first primitive unscored, labelled by
            its label head; DAgger's learner rollouts).

    Attributes:
        ticks: ticks planned since ``reset``.
        fallbacks: ticks of those that the full planner decided.
    """

    def __init__(
        self,
        policy: DistilledPolicy,
        params: PlannerParams | None = None,
        guard: bool = True,
        defer_labels: frozenset[Maneuver] = DEFER_LABELS,
    ) -> None:
        super().__init__(params, name="distilled", critics=CRITICS)
        self.policy = policy
        self.guard = guard
        self.defer_labels = defer_labels
        self.ticks = 0
        self.fallbacks = 0
        self._subtrees: dict[tuple[int, int], np.ndarray] = {}
        #: What the policy reads from the last tick (executed class, label, labeller state).
        self.memory: PolicyMemory = NO_MEMORY
        #: The last tick fell back on a stall; a speed-0 choice stays a stall until the policy moves.
        self._stalled = False
        #: The guard's stages of the last guarded tick [ms]: context (map, prediction), Psi, critics.
        self.stage_ms: dict[str, float] = {}
        self._warm_up_guard()

    def _warm_up_guard(self) -> None:
        """Score one subtree of a synthetic scene once per process: the guard's own compiled paths
        (``planner.fast.risk``'s transform and walk, the pair search of ``planner.fast.closest_approach``,
        the policy's map crop of ``planner.fast.distilled.policy``)
        compile here, at construction, not in the control loop's first guarded tick."""
        global _guard_warm
        if _guard_warm or not kernels.compiled():
            return
        _guard_warm = True
        walkers = (Walker(12.0, -0.75, 0.5, 0.0), Walker(15.0, 0.75, -1.0, 0.0))
        obs = hallway_observation(RobotState(10.0, -0.75, 0.0, 2.0), walkers, goal_x_m=48.0, track_hidden=True)
        params = self.params
        full_ahead = (params.first_speed_levels - 1) * params.first_turn_levels + params.first_turn_levels // 2
        self._guard(obs, params, min(full_ahead, class_count(params) - 1))
        features(obs, params)  # the policy's map crop (planner.fast.distilled.policy)
        self.reset()
        self.stage_ms = {}

    def reset(self) -> None:
        """Forget per-episode memory (labels, fallback counts)."""
        super().reset()
        self.ticks = 0
        self.fallbacks = 0
        self.memory = NO_MEMORY
        self._stalled = False

    @property
    def fallback_rate(self) -> float:
        """Share of the ticks since ``reset`` that fell back to the full planner."""
        return self.fallbacks / self.ticks if self.ticks else 0.0

    def choose(self, obs: Observation, params: PlannerParams | None = None) -> tuple[int, int]:
        """The policy's first-primitive class and auxiliary label index for ``obs`` (and ``self.memory``)."""
        action, label = self.policy.logits(features(obs, params if params is not None else self.params, self.memory))
        return int(np.argmax(action)), int(np.argmax(label))

    def _subtree(self, library: PrimitiveLibrary, params: PlannerParams, v_max_mps: float, choice: int) -> np.ndarray:
        """Rows of ``library`` whose first primitive is class ``choice``."""
        key = (id(library), choice)
        rows = self._subtrees.get(key)
        if rows is None:
            if len(self._subtrees) > 512:
                self._subtrees.clear()
            v_t, w_t = class_targets(params, v_max_mps)
            rows = np.flatnonzero(
                np.isclose(library.v_targets[:, 0], v_t[choice]) & np.isclose(library.omega_targets[:, 0], w_t[choice])
            )
            self._subtrees[key] = rows
        return rows

    def _plan(self, obs: Observation, params: PlannerParams) -> PlanResult:
        robot = obs.robot
        state = np.array([robot.x_m, robot.y_m, robot.theta_rad, robot.v_mps, robot.omega_radps])
        if not np.all(np.isfinite(state)) or obs.goal_W is None:
            return super()._plan(obs, params)
        self.ticks += 1
        self.stage_ms = {}
        t0 = time.perf_counter()
        choice, label = self.choose(obs, params)
        t1 = time.perf_counter()
        guarded: PlanResult | list[str]
        if not self.guard:
            guarded = self._unguarded(obs, params, choice, label)
        elif LABELS[label] in self.defer_labels:
            guarded = [f"maneuver {LABELS[label]} (deferred to peek)"]
        elif wrong_way(obs):
            # The caps judge risk, not progress: a policy facing away from the goal (out of its
            # training states) can drive away at full speed within every cap (demo-oncoming seed 1).
            guarded = ["wrong way (the goal is behind the robot)"]
        elif self._stalled and choice < params.first_turn_levels:
            # After a stall, a speed-0 choice again would stop the robot peek just set moving
            # (demo-oncoming seed 2: 3 s of stop-and-go); peek decides until the policy moves.
            guarded = ["stall (a speed-0 primitive right after a stall)"]
        else:
            guarded = self._guard(obs, params, choice)
        t2 = time.perf_counter()
        refused = not isinstance(guarded, PlanResult)
        self._stalled = not isinstance(guarded, PlanResult) and any(why.startswith("stall") for why in guarded)
        if isinstance(guarded, PlanResult):
            result = guarded
        else:
            self.fallbacks += 1
            result = super()._plan(obs, params)
            why = f"distilled guard: {', '.join(guarded)}; full planner"
            result = dataclasses.replace(result, reason=f"{result.reason}; {why}" if result.reason else why)
        extras = {
            **result.extras,
            "distilled_fallback": 1.0 if refused else 0.0,
            "distilled_fallback_rate": self.fallback_rate,
            "distilled_policy_ms": (t1 - t0) * 1e3,
            "distilled_guard_ms": (t2 - t1) * 1e3,
            "distilled_class": float(choice),
            "distilled_label": float(label),
            **self.stage_ms,
        }
        self._remember(obs, params, choice if not refused else None, result)
        return dataclasses.replace(result, extras=extras)

    def _remember(self, obs: Observation, params: PlannerParams, executed: int | None, result: PlanResult) -> None:
        """Keep what the next tick's features read: the executed class, the label, the labeller state."""
        if executed is None:
            v_max = float(min(params.v_max_mps or np.inf, obs.v_max_mps))
            executed = (
                plan_class(params, v_max, obs.robot, result.chosen.states) if result.chosen is not None else None
            )
        target, phase, max_sep = self._labeler.memory
        self.memory = PolicyMemory(executed, Maneuver(result.maneuver), phase, max_sep, target)

    def _tick_library(self, obs: Observation, params: PlannerParams) -> tuple[PrimitiveLibrary, float]:
        v_max = float(min(params.v_max_mps or np.inf, obs.v_max_mps))
        return self._get_library(params, Limits.from_params(params, v_max)), v_max

    def _guard(self, obs: Observation, params: PlannerParams, choice: int) -> PlanResult | list[str]:
        """The plan of the chosen subtree, or the names of the caps it exceeds (fallback)."""
        refused = guard.refusals_before_scoring(obs, params, choice)
        if refused:
            return refused
        library, v_max = self._tick_library(obs, params)
        rows = self._subtree(library, params, v_max, choice)
        if rows.size == 0:
            return ["no candidate has the chosen first primitive"]
        result, self.stage_ms = guard.score_subtree(self, obs, params, rows, self.policy.caps)
        return result

    def _unguarded(self, obs: Observation, params: PlannerParams, choice: int, label: int) -> PlanResult:
        """The policy's choice as is: the first step of its primitive, labelled by the label head."""
        v_max = float(min(params.v_max_mps or np.inf, obs.v_max_mps))
        v_t, w_t = class_targets(params, v_max)
        choice = min(choice, v_t.size - 1)
        first = PrimitiveLibrary(v_t[choice : choice + 1, None], w_t[choice : choice + 1, None], params.steps_per_primitive, params.dt_s)
        states = rollout(first, obs.robot, Limits.from_params(params, v_max), params.steps_per_primitive)
        return PlanResult(command=Command(float(states[0, 1, V]), float(states[0, 1, OMEGA])), maneuver=LABELS[label])


def make_distilled_planner(weights: str | Path | None = None, guard: bool = True, **overrides: Any) -> DistilledPlanner:
    """The ``distilled`` planner with the shipped weights (or ``weights``); overrides go to ``PlannerParams``.

    Raises:
        FileNotFoundError: no weights file.
        pydantic.ValidationError: a bad parameter field.
    """
    policy = DistilledPolicy.load(WEIGHTS_PATH if weights is None else weights)
    return DistilledPlanner(policy, PlannerParams(**overrides), guard=guard)
