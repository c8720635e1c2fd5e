"""The peek-and-pass planner on hand-built observations: contract, bad input, live parameters."""

from __future__ import annotations

import dataclasses
import math
import sys
import types

import numpy as np
import pytest
from pydantic import ValidationError

from planner.config import NOPEEK_C3, PlannerParams
from planner.peek_pass import PeekPassPlanner, make_nopeek_planner, make_peek_planner
from planner.prediction.base import Prediction, PredictionRequest
from planner.registry import make_planner
from planner.state import Maneuver, Observation, Planner, RobotState, TunablePlanner
from planner.synthetic import Walker, hallway_observation


def _behind_walker(time_s: float = 0.0) -> Observation:
    """Robot at 1 m/s, 2 m behind a 0.5 m/s walker in the right half of a 3 m hallway."""
    return hallway_observation(RobotState(5.0, -0.75, 0.0, 1.0), (Walker(7.0, -0.75, 0.5),), goal_x_m=48.0, time_s=time_s)


def test_registry_builds_both_variants_following_the_protocol() -> None:
    peek, nopeek = make_planner("peek"), make_planner("nopeek")
    assert isinstance(peek, Planner) and isinstance(nopeek, Planner)
    assert (peek.name, nopeek.name) == ("peek", "nopeek")
    assert isinstance(nopeek, PeekPassPlanner) and nopeek.params.c3 == NOPEEK_C3
    assert make_nopeek_planner(c3=5.0).params.c3 == 5.0


def test_plan_result_carries_scored_candidates_samples_and_psi() -> None:
    planner = make_peek_planner()
    result = planner.plan(_behind_walker())
    params = planner.params
    assert result.reason == ""
    assert result.chosen is not None and result.chosen is result.candidates[0]
    assert 1 < len(result.candidates) <= 20
    totals = [c.total for c in result.candidates]
    assert totals == sorted(totals)
    for cand in result.candidates:
        assert list(cand.terms) == ["goal", "heading", "static", "human", "contact", "failsafe_speed", "rho"]
        assert sum(cand.terms.values()) == pytest.approx(cand.total)
        assert cand.states.shape == (params.horizon_steps + 1, 5)
    assert result.predicted_W is not None
    assert result.predicted_W.shape == (1, params.prediction_samples, params.horizon_steps, 2)
    assert result.psi_W is not None and result.psi_W.shape == (params.psi_samples, params.horizon_steps, 2)
    assert result.extras["n_candidates"] >= 500
    for key in ("rho", "p_coll", "failed_peek", "cvar_peek"):
        assert math.isfinite(result.extras[key])
    assert result.compute_ms > 0.0
    assert result.command.is_finite()
    assert result.maneuver in (Maneuver.FOLLOW, Maneuver.PEEK, Maneuver.PASS)


def test_plan_never_drives_into_the_walker_ahead() -> None:
    result = make_peek_planner().plan(_behind_walker())
    assert result.chosen is not None
    walker_path = np.array([7.0, -0.75]) + np.outer(0.1 * np.arange(31), [0.5, 0.0])
    gap = np.linalg.norm(result.chosen.states[:, :2] - walker_path, axis=1)
    assert gap.min() > 0.55


def test_no_goal_non_finite_state_and_walls_stop_with_a_reason() -> None:
    planner = make_peek_planner()
    obs = _behind_walker()
    no_goal = planner.plan(dataclasses.replace(obs, goal_W=None))
    assert no_goal.maneuver is Maneuver.STOP and no_goal.command.v_mps == 0.0 and "goal" in no_goal.reason
    nan = planner.plan(dataclasses.replace(obs, robot=RobotState(math.nan, 0.0, 0.0)))
    assert nan.maneuver is Maneuver.STOP and "finite" in nan.reason
    boxed = np.ones_like(obs.static_occupied)
    stuck = planner.plan(dataclasses.replace(obs, static_occupied=boxed))
    # With the fail-safe nothing is admissible either: the robot brakes at the limit (no stored
    # contingency yet) rather than stopping dead; without it, the old stop with its reason.
    assert stuck.maneuver is Maneuver.STOP and "fail-safe" in stuck.reason
    assert stuck.command.v_mps == pytest.approx(obs.robot.v_mps - 0.2)
    old = make_peek_planner(failsafe=0).plan(dataclasses.replace(obs, static_occupied=boxed))
    assert old.maneuver is Maneuver.STOP and "feasible" in old.reason and old.command.v_mps == 0.0


def test_internal_failures_never_escape_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = make_peek_planner()

    def boom(*_: object, **__: object) -> None:
        raise RuntimeError("kaput")

    monkeypatch.setattr("planner.peek_pass.build_local_map", boom)
    result = planner.plan(_behind_walker())
    assert result.maneuver is Maneuver.STOP
    assert result.command.v_mps == 0.0 and result.command.omega_radps == 0.0
    assert "kaput" in result.reason


def test_a_failing_predictor_falls_back_to_cv_and_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = make_peek_planner()

    class Broken:
        name = "sgan"

        def predict(self, request: PredictionRequest) -> Prediction:
            raise RuntimeError("bad weights")

    monkeypatch.setattr(planner, "_get_predictor", lambda params: Broken())
    result = planner.plan(_behind_walker())
    assert result.chosen is not None
    assert "bad weights" in result.reason and result.extras["predictor_fallback"] == 1.0
    assert planner.predictor_name == "cv"


def test_set_params_swaps_in_the_validated_model_and_keeps_the_old_one_when_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    planner = make_peek_planner()
    assert isinstance(planner, TunablePlanner)
    before = planner.params
    with pytest.raises(ValidationError, match="alpha_peek"):
        before.with_changes({"alpha_peek": 0.0})  # validation is the caller's, once
    after = before.with_changes({"alpha_peek": 0.9, "eps_peek": 0.2})
    planner.set_params(after)
    assert planner.params is after and after.alpha_peek == 0.9

    def no_predictor(params: PlannerParams) -> None:
        raise FileNotFoundError("no weights file")

    monkeypatch.setattr(planner, "_get_predictor", no_predictor)
    with pytest.raises(FileNotFoundError):
        planner.set_params(after.with_changes({"predictor": "sgan"}))
    assert planner.params is after


def _chosen_and_rho(planner: PeekPassPlanner, obs: Observation) -> tuple[np.ndarray, float]:
    result = planner.plan(obs)
    assert result.chosen is not None
    return result.chosen.states, result.extras["cvar_peek"]


def test_changing_alpha_or_eps_between_ticks_changes_the_next_plan() -> None:
    # At 2 m/s, 3 m behind the walker: passing now is limited by the unseen risk. Without the
    # fail-safe: with it, the walker just seen is a source and the candidates it admits carry
    # no unseen risk for the change to act on.
    obs = hallway_observation(RobotState(5.0, -0.75, 0.0, 2.0), (Walker(8.0, -0.75, 0.5),), goal_x_m=48.0)
    planner = make_peek_planner(failsafe=0)
    first = planner.plan(obs)
    assert first.chosen is not None and first.chosen.terms["rho"] > 0.0  # the unseen risk binds
    base, _ = _chosen_and_rho(planner, obs)
    again, _ = _chosen_and_rho(planner, obs)
    np.testing.assert_array_equal(base, again)  # same input, same plan
    planner.set_params(planner.params.with_changes({"eps_peek": 1.0}))  # tolerate any unseen risk: pass blind
    relaxed, _ = _chosen_and_rho(planner, obs)
    assert not np.array_equal(relaxed, base)
    assert relaxed[-1, 0] > base[-1, 0]  # more progress when unseen risk is tolerated
    planner.set_params(planner.params.with_changes({"eps_peek": 0.0, "alpha_peek": 0.02}))  # only the worst cases: more careful
    careful, _ = _chosen_and_rho(planner, obs)
    assert not np.array_equal(careful, base)
    assert careful[-1, 0] <= base[-1, 0] + 1e-9


def test_labels_follow_behind_a_walker_when_the_passing_lane_is_taken() -> None:
    # An oncoming walker in the passing lane: the plan stays behind the slow walker.
    obs = hallway_observation(
        RobotState(5.0, -0.75, 0.0, 0.5),
        (Walker(6.6, -0.75, 0.5), Walker(8.0, 0.75, -1.0)),
        goal_x_m=48.0,
    )
    result = make_peek_planner().plan(obs)
    assert result.maneuver is Maneuver.FOLLOW
    assert result.chosen is not None and result.chosen.states[-1, 1] < 0.0


def test_switching_to_an_unavailable_sgan_reports_the_cv_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    broken = types.ModuleType("planner.prediction.sgan")

    def load_default_predictor(**_: object) -> object:
        raise FileNotFoundError("no weights file")

    broken.load_default_predictor = load_default_predictor  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "planner.prediction.sgan", broken)
    planner = make_peek_planner()
    planner.set_params(planner.params.with_changes({"predictor": "sgan"}))
    result = planner.plan(_behind_walker())
    assert result.chosen is not None
    assert "sgan unavailable" in result.reason and "no weights file" in result.reason
    assert result.extras["predictor_fallback"] == 1.0


def test_a_non_finite_track_stops_the_robot_with_a_reason_instead_of_raising() -> None:
    obs = _behind_walker()
    bad = dataclasses.replace(obs.tracks[0], position_W=np.array([math.nan, 0.0]), history_W=np.full((8, 2), math.nan))
    result = make_peek_planner().plan(dataclasses.replace(obs, tracks=(bad,)))
    assert result.maneuver is Maneuver.STOP and result.command.v_mps == 0.0
    assert "not finite" in result.reason


def test_a_robot_facing_away_from_the_goal_turns_back_instead_of_standing_still() -> None:
    obs = hallway_observation(RobotState(5.0, -0.6, -2.7, 0.0), (), goal_x_m=48.0)
    planner = make_peek_planner()
    result = planner.plan(obs)
    assert result.chosen is not None
    theta_end = result.chosen.states[-1, 2]
    assert np.cos(theta_end) > np.cos(-2.7) + 0.3  # turned towards +x
