"""The braking check: a candidate counts as clear of walls only if the full stop one step ahead is clear too."""

from __future__ import annotations

import numpy as np

from planner.config import PlannerParams
from planner.peek_pass import make_peek_planner
from planner.primitives import Limits, braking_rollouts, build_library, rollout
from planner.state import RobotState
from planner.synthetic import hallway_observation


def test_the_stop_from_a_state_is_the_next_ticks_candidate_zero_from_that_state() -> None:
    params = PlannerParams()
    limits = Limits.from_params(params, 3.0)
    library = build_library(params, limits)
    robot = RobotState(2.0, -0.5, 0.3, 2.4, 0.4)
    states = rollout(library, robot, limits, params.horizon_steps)
    one_ahead = states[:, 1]
    stops = braking_rollouts(one_ahead, limits, params.horizon_steps, params.dt_s)
    for n in (0, 7, 123):
        x, y, th, v, w = one_ahead[n]
        expected = rollout(library, RobotState(x, y, th, v, w), limits, params.horizon_steps)[0]
        np.testing.assert_allclose(stops[n], expected, atol=1e-12)
    assert np.all(stops[:, -1, 3] == 0.0)  # every stop ends at rest within the horizon from 2.4 m/s


def test_with_the_check_fewer_candidates_are_clear_heading_fast_towards_a_wall() -> None:
    # 3 m/s, 0.5 rad towards the side wall 1.1 m away: some candidates clear the wall over their
    # own 3 s (they turn away later) but leave the robot, one step ahead, unable to stop before it.
    obs = hallway_observation(RobotState(10.0, 0.1, 0.5, 3.0), (), goal_x_m=40.0)
    clear = make_peek_planner().build_context(obs).p_static < 1.0
    clear_checked = make_peek_planner(braking_check=1).build_context(obs).p_static < 1.0
    assert np.all(clear_checked <= clear)  # the check only removes candidates
    assert 0 < clear_checked.sum() < clear.sum()  # measured: 135 of 147
    assert clear_checked[0]  # the full stop from here is clear, and so is its own stop
