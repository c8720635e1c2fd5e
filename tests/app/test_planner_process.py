"""The planner in a child process: same answers, parameters validated in the parent, restarts."""

from __future__ import annotations

from collections.abc import Iterator

import pydantic
import pytest

from app.planner_process import ProcessPlanner
from planner.state import Observation

sim_backend = pytest.importorskip("sim.backend")


@pytest.fixture(scope="module")
def obs() -> Observation:
    with sim_backend.SimBackend("hallway-25", seed=1) as backend:
        observation: Observation = backend.observe()
        return observation


@pytest.fixture(scope="module")
def planner() -> Iterator[ProcessPlanner]:
    p = ProcessPlanner("peek", timeout_s=20.0)
    p.start()
    yield p
    p.close()


def test_plans_in_the_child_and_applies_parameter_changes(
    planner: ProcessPlanner, obs: Observation
) -> None:
    first = planner.plan(obs)
    assert first.chosen is not None and first.chosen.terms["goal"] > 0.0
    assert planner.predictor_name == "cv"
    planner.update_params({"c1": 0.0})
    assert planner.params.c1 == 0.0
    second = planner.plan(obs)
    assert second.chosen is not None and second.chosen.terms["goal"] == 0.0


def test_bad_parameters_are_refused_in_the_parent(planner: ProcessPlanner) -> None:
    with pytest.raises(pydantic.ValidationError, match="alpha_peek"):
        planner.update_params({"alpha_peek": 2.0})
    assert planner.params.alpha_peek <= 1.0


def test_a_dead_child_is_replaced_with_the_same_params(
    planner: ProcessPlanner, obs: Observation
) -> None:
    planner.update_params({"c1": 0.0})
    old_pid = planner._proc.pid
    planner._proc.kill()
    planner._proc.join()
    again = planner.plan(obs)
    assert planner._proc.pid != old_pid
    assert again.chosen is not None and again.chosen.terms["goal"] == 0.0


def test_a_slow_child_becomes_a_stop_with_the_reason(obs: Observation) -> None:
    slow = ProcessPlanner("peek", timeout_s=1e-6)  # waits ~1 ms (poll granularity)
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
