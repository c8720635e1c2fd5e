"""The cost as critics: each term declares its parameters, scales with its weight, and the plan sums them."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.critics import CRITICS, NOPEEK_CRITICS, Critic, TickContext
from planner.critics.base import CriticParams
from planner.critics.goal import GoalCritic, GoalParams
from planner.critics.heading import HeadingParams
from planner.critics.observed_humans import observed_human_risk
from planner.peek_pass import PeekPassPlanner
from planner.state import Observation, RobotState
from planner.synthetic import Walker, door_observation, hallway_observation

#: Cost parameters: each must be read by some critic (the others shape the tick context).
COST_PARAMS = {
    "c1", "c2", "c3", "c_contact", "c_heading", "alpha_coll", "alpha_contact", "alpha_peek", "eps_peek",
    "goal_linear_gain_m", "human_band_m", "human_band_speed_floor", "human_band_speed_power",
    "human_band_walking_mps", "psi_band_m", "psi_time_constant_s", "human_radius_m",
    "psi_toward_eye_fraction", "reaction_time_s", "reveal_check_steps", "footprint_lidar_range_m",
    "footprint_camera_range_m", "footprint_camera_half_fov_rad", "c_failsafe_speed",
}  # fmt: skip


#: The scenes below are single ticks right after the walker is first seen, so the fail-safe
#: counts the walker as a source (``failsafe_emerged_hold_s``) and admits no candidate
#: moving at 1.5 m/s towards it: the critics are scored without it.
NO_FAILSAFE = PlannerParams(failsafe=0)


def _close_walker() -> Observation:
    """Robot at 1.5 m/s, 1.2 m behind a 0.3 m/s walker in its lane: some candidates touch the walker,
    some hit the wall, and the walker hides part of the hallway."""
    return hallway_observation(RobotState(5.0, -0.75, 0.0, 1.5), (Walker(6.2, -0.75, 0.3),), goal_x_m=48.0)


@pytest.fixture(scope="module")
def ctx() -> TickContext:
    return PeekPassPlanner(NO_FAILSAFE).build_context(_close_walker())


def test_the_registry_holds_one_critic_per_term_in_summation_order() -> None:
    assert [c.name for c in CRITICS] == ["goal", "heading", "static", "human", "contact", "failsafe_speed", "rho"]
    assert [c.weight for c in CRITICS] == ["c1", "c_heading", "c2", "c2", "c_contact", "c_failsafe_speed", "c3"]


def test_every_cost_parameter_is_declared_by_a_critic_and_every_declaration_is_a_field() -> None:
    declared = {p for c in CRITICS + NOPEEK_CRITICS for p in c.params}
    assert declared == COST_PARAMS
    assert declared <= set(PlannerParams.model_fields)
    for critic in CRITICS:
        assert critic.weight in critic.params


def test_every_critic_reads_its_own_parameters_through_a_typed_view() -> None:
    params = PlannerParams().with_changes({"c1": 2.5, "alpha_contact": 0.3, "psi_time_constant_s": 1.7})
    views = {}
    for critic in CRITICS + NOPEEK_CRITICS:
        names = critic.view.names()
        assert set(critic.params) <= set(names), critic.name
        view = critic.view.of(params)
        assert dataclasses.is_dataclass(view) and isinstance(view, CriticParams)
        assert dataclasses.asdict(view) == {n: getattr(params, n) for n in names}
        views[critic.name] = type(view).__name__
    assert views == {"goal": "GoalParams", "heading": "HeadingParams", "static": "StaticParams",
                     "human": "HumanParams", "contact": "ContactParams", "failsafe_speed": "FailsafeSpeedParams",
                     "rho": "UnseenSpaceParams"}
    assert [type(c.view.of(params)).__name__ for c in CRITICS][-1] == "RhoParams"


def test_a_view_is_built_once_per_tick(ctx: TickContext) -> None:
    assert ctx.shared(HeadingParams.of_tick) is ctx.shared(HeadingParams.of_tick)
    assert ctx.shared(HeadingParams.of_tick) == HeadingParams(c_heading=ctx.params.c_heading)


def test_a_critic_whose_view_lacks_a_declared_parameter_fails_when_defined() -> None:
    with pytest.raises(TypeError, match="its view CriticParams lacks"):

        class NoView(Critic):
            name = "no-view"
            weight = "c1"
            params = ("c1",)

            def score(self, ctx: TickContext) -> np.ndarray:
                return np.zeros(ctx.size)

    with pytest.raises(TypeError, match="its view HeadingParams lacks"):

        class Mismatch(Critic):
            name = "mismatch"
            weight = "c1"
            params = ("c1",)
            view = HeadingParams

            def score(self, ctx: TickContext) -> np.ndarray:
                return np.zeros(ctx.size)


def test_a_critic_that_declares_an_unknown_parameter_or_omits_its_weight_fails_when_defined() -> None:
    with pytest.raises(TypeError, match="unknown PlannerParams fields"):

        class Typo(Critic):
            name = "typo"
            weight = "c_1"
            params = ("c_1",)

            def score(self, ctx: TickContext) -> np.ndarray:
                return np.zeros(ctx.size)

    with pytest.raises(TypeError, match="weight"):

        class NoWeight(Critic):
            name = "no-weight"
            weight = "c1"
            params = ("goal_linear_gain_m",)

            def score(self, ctx: TickContext) -> np.ndarray:
                return np.zeros(ctx.size)


def _beside_a_door() -> TickContext:
    """A tick with the fail-safe on and its speed term weighted, beside a door (the scenes above
    run with the fail-safe off, where the term is 0)."""
    obs = door_observation(RobotState(12.0, 0.6, 0.0, 1.0), door_x_m=14.0, range_m=10.0)
    return PeekPassPlanner(PlannerParams(c_failsafe_speed=50.0)).build_context(obs)


@pytest.mark.parametrize("critic", CRITICS, ids=lambda c: c.name)
def test_each_score_is_one_finite_value_per_candidate_and_linear_in_its_weight(
    ctx: TickContext, critic: Critic
) -> None:
    if critic.name == "failsafe_speed":
        ctx = _beside_a_door()
    base = critic.score(ctx)
    assert base.shape == (ctx.size,) and np.all(np.isfinite(base))
    assert np.any(base > 0.0)  # the scene exercises every term
    weight = getattr(ctx.params, critic.weight)
    for factor in (0.0, 2.0):
        scaled = dataclasses.replace(ctx, params=ctx.params.with_changes({critic.weight: factor * weight}))
        np.testing.assert_allclose(critic.score(scaled), factor * base, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("name", ["human", "contact", "rho"])
def test_the_risk_critics_score_zero_for_candidates_that_hit_a_wall(ctx: TickContext, name: str) -> None:
    (critic,) = [c for c in CRITICS if c.name == name]
    walled = np.setdiff1d(np.arange(ctx.size), ctx.free)
    assert walled.size > 0
    assert np.all(critic.score(ctx)[walled] == 0.0)


def test_terms_computed_together_are_evaluated_once_per_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.critics.observed_humans.critic as observed

    calls = []
    real = observed.human_risk_terms

    def counting(*args: object, **kwargs: object) -> tuple[np.ndarray, np.ndarray]:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(observed, "human_risk_terms", counting)
    fresh = PeekPassPlanner(NO_FAILSAFE).build_context(_close_walker())
    human, contact = (c for c in CRITICS if c.name in ("human", "contact"))
    human.score(fresh), contact.score(fresh), contact.score(fresh)
    assert len(calls) == 1
    assert fresh.shared(observed_human_risk) is fresh.shared(observed_human_risk)
    # A context with other parameters starts afresh rather than reusing these results.
    wider = dataclasses.replace(fresh, params=fresh.params.with_changes({"alpha_coll": 1.0}))
    assert not np.array_equal(wider.shared(observed_human_risk).p_coll, fresh.shared(observed_human_risk).p_coll)
    assert len(calls) == 2


def test_the_plan_sums_the_critics_in_order_and_reports_contact_apart_from_human() -> None:
    planner = PeekPassPlanner(NO_FAILSAFE)
    result = planner.plan(_close_walker())
    params, terms = planner.params, planner.last_terms
    assert list(terms) == ["goal", "heading", "static", "human", "contact", "failsafe_speed", "rho", "total"]
    expected = (terms["goal"] + terms["heading"] + terms["static"] + terms["human"] + terms["contact"]
                + terms["failsafe_speed"] + terms["rho"])
    assert np.array_equal(terms["total"], expected)
    assert terms["contact"].max() > 0.0
    chosen = result.chosen
    assert chosen is not None
    assert list(chosen.terms) == ["goal", "heading", "static", "human", "contact", "failsafe_speed", "rho"]
    assert chosen.terms["human"] == pytest.approx(params.c2 * result.extras["p_human"], rel=1e-12)
    assert chosen.terms["contact"] == pytest.approx(params.c_contact * result.extras["p_contact"], rel=1e-12)


class _StayRight(Critic):
    """A critic written in a test: prefer ending near the right wall (y = -1.5 m)."""

    name = "stay-right"
    weight = "c1"
    params: ClassVar[tuple[str, ...]] = ("c1",)
    view = GoalParams

    def score(self, ctx: TickContext) -> np.ndarray:
        c1 = ctx.shared(GoalParams.of_tick).c1
        return np.asarray(c1 * 100.0 * np.abs(ctx.states[:, -1, 1] + 1.5), dtype=float)


def test_a_new_critic_is_summed_and_reported_without_touching_the_planner() -> None:
    obs = hallway_observation(RobotState(5.0, 0.0, 0.0, 1.0), (), goal_x_m=48.0)
    plain = PeekPassPlanner().plan(obs)
    planner = PeekPassPlanner(critics=(*CRITICS, _StayRight()))
    right = planner.plan(obs)
    assert right.chosen is not None and plain.chosen is not None
    assert list(right.chosen.terms)[-1] == "stay-right"
    assert right.chosen.total == pytest.approx(sum(right.chosen.terms.values()))
    assert right.chosen.states[-1, 1] < plain.chosen.states[-1, 1] - 0.2  # it steers right


def test_a_planner_sums_only_the_critics_it_is_given() -> None:
    planner = PeekPassPlanner(NO_FAILSAFE, critics=(GoalCritic(),))
    result = planner.plan(_close_walker())
    assert list(planner.last_terms) == ["goal", "total"]
    assert np.array_equal(planner.last_terms["total"], planner.last_terms["goal"])
    assert result.chosen is not None and list(result.chosen.terms) == ["goal"]
    with pytest.raises(ValueError, match="distinct"):
        PeekPassPlanner(critics=(GoalCritic(), GoalCritic()))


def test_the_goal_pull_per_metre_does_not_fade_near_the_goal() -> None:
    from planner.critics.goal import goal_cost

    goal = np.array([20.0, 0.0])

    def pull(x_m: float, gain: float | None) -> float:
        """Cost saved by standing 0.5 m closer to the goal at ``x_m``."""
        here = np.full((1, 5, 2), [x_m, 0.0])
        nearer = np.full((1, 5, 2), [x_m + 0.5, 0.0])
        return float(goal_cost(here, goal, gain)[0] - goal_cost(nearer, goal, gain)[0])

    assert pull(19.0, 24.0) == pytest.approx(pull(10.0, 24.0)) == pytest.approx(12.0)
    # the paper's squared distance pulls ten times less 1 m before the goal than 10 m before it
    assert pull(19.0, None) < 0.1 * pull(10.0, None)
