"""Rear-yield model: a fast human closing in from behind is predicted to slow or swerve."""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.peek_pass import make_peek_planner
from planner.prediction.rear_yield import KEEP_GAP_M, apply_rear_yield
from planner.state import Observation
from sim.backend import SimBackend
from tests.experiments.test_panic import rear_runner


def _first_observation(speed_mps: float = 3.0, robot_x_m: float = 12.0) -> Observation:
    """After 0.5 s: the robot standing at ``robot_x_m``, a walker that started at x = 2 m coming up behind."""
    scenario = dataclasses.replace(rear_runner(speed_mps), robot_start=(robot_x_m, -0.75, 0.0))
    backend = SimBackend(scenario)
    with backend:
        for _ in range(5):
            backend.observe()
            backend.advance(0.1)
        return backend.observe()


def test_a_fast_rear_human_is_predicted_to_slow_or_swerve() -> None:
    obs = _first_observation()
    assert len(obs.tracks) == 1
    plain = make_peek_planner(rear_model="none").build_context(obs).samples_W
    yielded = make_peek_planner(rear_model="yield").build_context(obs).samples_W
    assert plain.shape == yielded.shape
    robot_x = obs.robot.position_W[0] + obs.robot.v_mps * 0.1 * np.arange(1, plain.shape[2] + 1)
    # Without the model the straight samples run into the robot's path; with it none gets closer than
    # the kept gap while still in the robot's lane, and some step aside instead.
    in_lane = np.abs(yielded[0, :, :, 1] - obs.robot.position_W[1]) < 0.7
    assert (plain[0, :, :, 0] > robot_x - 0.3).any()
    assert not (in_lane & (yielded[0, :, :, 0] > robot_x - KEEP_GAP_M + 1e-6)).any()
    lateral_moved = np.abs(yielded[0, :, -1, 1] - plain[0, :, -1, 1])
    slowed = plain[0, :, -1, 0] - yielded[0, :, -1, 0]
    assert (lateral_moved > 0.5).sum() >= 4
    assert (slowed > 0.5).sum() >= 4


def test_a_closing_human_who_shows_no_adjustment_by_the_measured_onset_is_not_yielding() -> None:
    # 4 m behind at 3 m/s: time to contact 0.6 s, under the 1.7 s by which 90 % of people adjust.
    obs = _first_observation(robot_x_m=6.0)
    plain = make_peek_planner(rear_model="none").build_context(obs).samples_W
    yielded = make_peek_planner(rear_model="yield").build_context(obs).samples_W
    np.testing.assert_array_equal(plain, yielded)


def test_rear_model_none_is_bit_for_bit_the_plain_prediction() -> None:
    obs = _first_observation()
    default = make_peek_planner()
    none = make_peek_planner(rear_model="none")
    np.testing.assert_array_equal(default.build_context(obs).samples_W, none.build_context(obs).samples_W)
    a, b = default.plan(obs), none.plan(obs)
    assert a.command == b.command


def test_humans_ahead_or_slower_are_left_alone() -> None:
    samples = np.random.default_rng(0).normal(size=(2, 5, 10, 2))
    positions = np.array([[8.0, 0.0], [2.0, 0.0]])  # one ahead, one behind but slower
    velocities = np.array([[3.0, 0.0], [0.5, 0.0]])
    out = apply_rear_yield(
        samples, positions, velocities, np.array([5.0, 0.0]), np.array([1.0, 0.0]), np.array([1.0, 0.0]), 0.3, 0.1
    )
    assert out is samples
