"""Every baseline drives the planner contract: reaches the goal, avoids walkers, never raises.

The hand-built hallway's walkers ignore the robot, so avoiding them is up to
the planner alone; the simulator's trials (``test_sim_trials.py``) have
reacting crowds.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.registry import make_planner
from planner.state import Maneuver, Planner, RobotState
from tests.scenes import GOAL, START, Hallway, crossing_hallway, drive, oncoming_hallway

BASELINES = ("cadrl", "psmm", "hateb")


@pytest.fixture(scope="module", params=BASELINES)
def planner(request: pytest.FixtureRequest) -> Planner:
    return make_planner(request.param)


def test_follows_the_planner_protocol(planner: Planner) -> None:
    assert isinstance(planner, Planner)
    assert planner.name in BASELINES


def test_reaches_the_goal_of_an_empty_hallway(planner: Planner) -> None:
    out = drive(planner, Hallway(), START, GOAL, max_time_s=20.0)
    assert out.reached
    assert out.min_wall_gap_m > 0.0
    # full speed is 3 m/s over 22 m: a baseline should not crawl
    assert out.time_s < 14.0


@pytest.mark.parametrize("from_left", [True, False])
def test_avoids_a_crossing_walker(planner: Planner, from_left: bool) -> None:
    out = drive(planner, crossing_hallway(from_left), START, GOAL, max_time_s=25.0)
    assert out.reached
    assert out.min_human_gap_m > 0.0
    assert out.min_wall_gap_m > 0.0


def test_avoids_an_oncoming_walker_in_its_lane(planner: Planner) -> None:
    out = drive(planner, oncoming_hallway(), START, GOAL, max_time_s=25.0)
    assert out.reached
    assert out.min_human_gap_m > 0.0
    assert out.min_wall_gap_m > 0.0


def test_stops_without_a_goal(planner: Planner) -> None:
    obs = Hallway().observe(0.0, START, GOAL)
    from dataclasses import replace

    result = planner.plan(replace(obs, goal_W=None))
    assert result.maneuver is Maneuver.STOP
    assert result.command.v_mps == 0.0 and result.command.omega_radps == 0.0


def test_bad_input_becomes_a_stop_not_an_exception(planner: Planner) -> None:
    obs = Hallway().observe(0.0, START, GOAL)
    from dataclasses import replace

    broken = replace(obs, static_occupied=np.zeros((3, 3), dtype=bool))  # shape disagrees with the grid
    result = planner.plan(broken)
    assert result.maneuver is Maneuver.STOP
    assert result.reason


def test_plans_carry_states_terms_and_time(planner: Planner) -> None:
    planner.reset()
    obs = crossing_hallway(True).observe(0.0, RobotState(4.0, -0.75, 0.0, 2.0), GOAL)
    result = planner.plan(obs)
    assert result.command.is_finite()
    assert result.chosen is not None
    assert result.chosen.states.ndim == 2 and result.chosen.states.shape[1] == 5
    assert np.all(np.isfinite(result.chosen.states))
    assert result.chosen.terms
    assert result.compute_ms > 0.0
    assert result.maneuver in {Maneuver.CRUISE, Maneuver.FOLLOW, Maneuver.PASS}
