"""The planner in a child process: same answers, the validated model handed down to the child, restarts."""

from __future__ import annotations

from collections.abc import Iterator

import pydantic
import pytest

from app.runtime.planner_process import ProcessPlanner, TunableProcessPlanner, spawn_planner
from app.runtime.soft_search import CANDIDATE_LEVEL, shrink
from planner.config import PlannerParams
from planner.state import Observation, TunablePlanner

sim_backend = pytest.importorskip("sim.backend")


@pytest.fixture(scope="module")
def obs() -> Observation:
    with sim_backend.SimBackend("hallway-25", seed=1) as backend:
        observation: Observation = backend.observe()
        return observation


@pytest.fixture(scope="module")
def planner() -> Iterator[TunableProcessPlanner[PlannerParams]]:
    p = spawn_planner("peek", timeout_s=20.0)
    assert isinstance(p, TunableProcessPlanner) and isinstance(p, TunablePlanner)
    p.start()
    yield p
    p.close()


def test_plans_in_the_child_and_takes_the_validated_model(
    planner: TunableProcessPlanner[PlannerParams], obs: Observation
) -> None:
    first = planner.plan(obs)
    assert first.chosen is not None and first.chosen.terms["goal"] > 0.0
    assert planner.predictor_name == "cv"
    new = planner.params.with_changes({"c1": 0.0})
    planner.set_params(new)
    assert planner.params is new  # what params shows is the model handed down, not a copy
    second = planner.plan(obs)
    assert second.chosen is not None and second.chosen.terms["goal"] == 0.0
    planner.set_params(new.with_changes({"c1": 1.0}))  # and back: the child follows each model
    third = planner.plan(obs)
    assert third.chosen is not None and third.chosen.terms["goal"] == first.chosen.terms["goal"]


def test_the_model_is_validated_before_it_reaches_the_planner(
    planner: TunableProcessPlanner[PlannerParams],
) -> None:
    before = planner.params
    with pytest.raises(pydantic.ValidationError, match="alpha_peek"):
        planner.set_params(before.with_changes({"alpha_peek": 2.0}))
    assert planner.params is before


def test_a_planner_without_parameters_is_not_tunable() -> None:
    p = spawn_planner("follow")
    try:
        assert type(p) is ProcessPlanner and not isinstance(p, TunablePlanner)
    finally:
        p.close()


def test_a_dead_child_is_replaced_with_the_same_params(
    planner: TunableProcessPlanner[PlannerParams], obs: Observation
) -> None:
    planner.set_params(planner.params.with_changes({"c1": 0.0}))
    old_pid = planner._proc.pid
    planner._proc.kill()
    planner._proc.join()
    again = planner.plan(obs)
    assert planner._proc.pid != old_pid
    assert again.chosen is not None and again.chosen.terms["goal"] == 0.0


def test_a_slow_child_becomes_a_stop_with_the_reason(obs: Observation) -> None:
    slow = spawn_planner("peek", timeout_s=1e-6)  # waits ~1 ms (poll granularity)
    slow.start()
    try:
        result = slow.plan(obs)
        assert result.command.v_mps == 0.0 and "timed out" in result.reason
        assert slow._proc is None  # killed; the next tick starts a fresh child
    finally:
        slow.close()


def test_a_closed_planner_only_stops(obs: Observation) -> None:
    p = ProcessPlanner("follow")
    p.start()
    p.close()
    result = p.plan(obs)
    assert result.command.v_mps == 0.0 and result.reason == "planner closed"
    assert p._proc is None


def test_a_tick_planned_with_another_set_leaves_the_params_and_the_next_tick_plans_with_them(
    planner: TunableProcessPlanner[PlannerParams], obs: Observation
) -> None:
    configured = planner.params
    full = planner.plan(obs)
    shrunk = shrink(configured, CANDIDATE_LEVEL)  # the live loop's smaller soft search
    small = planner.plan_with(obs, shrunk)
    assert planner.params is configured
    again = planner.plan(obs)
    # the child scored the candidate subset with the shrunk set, the whole tree before and after;
    # the fail-safe's test ran on every tick
    assert small.extras["failsafe_admissible"] < full.extras["failsafe_admissible"]
    assert again.extras["failsafe_admissible"] == full.extras["failsafe_admissible"]
    assert small.psi_W is not None and full.psi_W is not None and again.psi_W is not None
    assert small.psi_W.shape[0] < full.psi_W.shape[0] == again.psi_W.shape[0]
