"""The ``blind`` arm: registered by name, the peek planner with c3 = 0, and it drives an episode."""

from __future__ import annotations

import pytest

from experiments.episode import run_episode
from planner.config import PlannerParams
from planner.registry import PLANNERS, available_planners, make_planner


def test_blind_is_registered_and_listed_after_the_other_peek_arms() -> None:
    assert "blind" in PLANNERS and "blind" in available_planners()
    names = list(PLANNERS)
    assert names.index("peek") < names.index("nopeek") < names.index("blind")


def test_blind_is_the_peek_planner_with_no_unseen_risk_weight() -> None:
    blind, peek = make_planner("blind"), make_planner("peek")
    assert blind.name == "blind" and type(blind) is type(peek)
    assert blind.params.c3 == 0.0 and peek.params.c3 > 0.0
    # Every other parameter is peek's.
    assert blind.params.model_dump(exclude={"c3"}) == peek.params.model_dump(exclude={"c3"})
    assert make_planner("blind", c1=2.0).params.c1 == 2.0 == PlannerParams(c1=2.0).c1
    assert make_planner("blind", c3=0.0).params.c3 == 0.0


def test_blind_refuses_a_nonzero_c3() -> None:
    with pytest.raises(ValueError, match="c3"):
        make_planner("blind", c3=200.0)


def test_blind_runs_an_episode_with_hidden_walkers() -> None:
    result = run_episode("occluded-oncoming", "blind", seed=1000, max_time_s=3.0)
    assert result.metrics["planner"] == "blind"
    assert result.metrics["ticks"] == len(result.maneuvers) == 30
    assert result.trajectory[-1, 0] > result.trajectory[0, 0]  # it moved down the hallway
