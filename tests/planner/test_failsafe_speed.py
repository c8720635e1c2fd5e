"""The fail-safe speed term: it prices the speed the travel-time field would withhold ahead
(planner.critics.failsafe_speed, docs/PLANNER.md "Fail-safe speed term")."""

from __future__ import annotations

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.critics import CRITICS, NOPEEK_CRITICS, TickContext
from planner.critics.failsafe_speed import LOOKUP_TIMES_S, withheld_speed_fraction
from planner.peek_pass import PeekPassPlanner
from planner.state import RobotState
from planner.synthetic import door_observation

DOOR_X_M = 14.0


def _beside_the_door(params: PlannerParams) -> TickContext:
    """The robot 1 m/s, 2 m before a door in the left wall, 0.6 m left of the hallway's middle."""
    obs = door_observation(RobotState(12.0, 0.6, 0.0, 1.0), door_x_m=DOOR_X_M, range_m=10.0)
    return PeekPassPlanner(params).build_context(obs)


def test_every_arm_of_the_peek_family_carries_the_term() -> None:
    for critics in (CRITICS, NOPEEK_CRITICS):
        assert "failsafe_speed" in [c.name for c in critics]


def test_with_the_fail_safe_off_nothing_is_withheld() -> None:
    ctx = _beside_the_door(PlannerParams(failsafe=0, c_failsafe_speed=50.0))
    assert ctx.failsafe is None
    assert np.all(withheld_speed_fraction(ctx) == 0.0)


def test_beside_a_door_candidates_that_keep_away_from_it_are_withheld_less() -> None:
    ctx = _beside_the_door(PlannerParams(c_failsafe_speed=50.0))
    assert ctx.failsafe is not None and ctx.free.size > 0
    short = withheld_speed_fraction(ctx)
    assert np.all((short >= 0.0) & (short <= 1.0))
    step = round(LOOKUP_TIMES_S[-1] / ctx.params.dt_s) - 1
    y = ctx.xy[ctx.free, step, 1]
    x = ctx.xy[ctx.free, step, 0]
    near = (y > 0.8) & (x > DOOR_X_M - 1.0)  # at the door's side of the hallway by 1.5 s, close to it
    away = y < 0.0  # across the middle
    assert near.any() and away.any()
    assert short[ctx.free][away].mean() < short[ctx.free][near].mean()
    # The term is its weight times the fraction, and only the free candidates are scored.
    critic = next(c for c in CRITICS if c.name == "failsafe_speed")
    assert critic.score(ctx) == pytest.approx(50.0 * short)
    out = np.setdiff1d(np.arange(ctx.size), ctx.free)
    assert np.all(short[out] == 0.0)


def test_a_zero_weight_scores_nothing() -> None:
    ctx = _beside_the_door(PlannerParams(c_failsafe_speed=0.0))
    critic = next(c for c in CRITICS if c.name == "failsafe_speed")
    assert np.all(critic.score(ctx) == 0.0)
