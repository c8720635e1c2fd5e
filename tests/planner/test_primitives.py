"""Motion primitives: enough candidates, a stop, every rollout within the limits, and rollouts that
commute with rigid motions (and mirror) of the start pose."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.config import PlannerParams
from planner.primitives import OMEGA, THETA, Limits, V, X, Y, build_library, rollout
from planner.state import RobotState


def _limits(v_max: float = 3.0) -> Limits:
    return Limits.from_params(PlannerParams(), v_max)


def test_default_library_has_500_candidates_over_3_s_and_a_stop_first() -> None:
    params = PlannerParams()
    lib = build_library(params, _limits())
    assert lib.size >= 500
    assert lib.horizon_steps * lib.dt_s >= 3.0 - 1e-9
    states = rollout(lib, RobotState(0.0, 0.0, 0.0, 2.0, 0.3), _limits(), params.horizon_steps)
    assert states.shape == (lib.size, params.horizon_steps + 1, 5)
    assert states[0, -1, V] == 0.0 and states[0, -1, OMEGA] == 0.0
    # Braking from 2 m/s at 2 m/s^2 covers at most 1 m.
    assert np.hypot(states[0, -1, X], states[0, -1, Y]) <= 1.0 + 1e-9


def test_library_spans_straight_left_and_right() -> None:
    params = PlannerParams()
    states = rollout(build_library(params, _limits()), RobotState(0.0, 0.0, 0.0, 1.0), _limits(), params.horizon_steps)
    end_y = states[:, -1, Y]
    assert end_y.min() < -1.0 and end_y.max() > 1.0
    assert states[:, -1, X].max() > 6.0


@settings(max_examples=60, deadline=None)
@given(
    v0=st.floats(0.0, 3.5),
    w0=st.floats(-2.0, 2.0),
    th0=st.floats(-np.pi, np.pi),
    v_max=st.floats(0.5, 3.0),
    a_max=st.floats(0.5, 4.0),
    w_max=st.floats(0.3, 2.0),
)
def test_every_rollout_respects_the_limits(v0: float, w0: float, th0: float, v_max: float, a_max: float, w_max: float) -> None:
    params = PlannerParams(a_max_mps2=a_max, a_brake_mps2=a_max, omega_max_radps=w_max, first_turn_levels=5)
    limits = Limits.from_params(params, v_max)
    states = rollout(build_library(params, limits), RobotState(1.0, -0.5, th0, v0, w0), limits, params.horizon_steps)
    dt = params.dt_s
    dv = np.diff(states[:, :, V], axis=1)
    dw = np.diff(states[:, :, OMEGA], axis=1)
    assert np.all(dv <= a_max * dt + 1e-9) and np.all(dv >= -a_max * dt - 1e-9)
    assert np.all(np.abs(dw) <= params.omega_acc_max_radps2 * dt + 1e-9)
    assert np.all(states[:, :, V] >= -1e-12)
    assert np.all(states[:, :, V] <= max(v_max, v0) + 1e-9)
    assert np.all(np.abs(states[:, :, OMEGA]) <= max(w_max, abs(w0)) + 1e-9)
    # Positions follow the unicycle: each step moves at most the mean speed times dt.
    step = np.hypot(np.diff(states[:, :, X], axis=1), np.diff(states[:, :, Y], axis=1))
    v_mid = 0.5 * (states[:, 1:, V] + states[:, :-1, V])
    assert np.all(step <= v_mid * dt + 1e-9)
    dth = np.diff(states[:, :, THETA], axis=1)
    w_mid = 0.5 * (states[:, 1:, OMEGA] + states[:, :-1, OMEGA])
    np.testing.assert_allclose(dth, w_mid * dt, atol=1e-9)


def _stepwise(library, robot: RobotState, limits: Limits, steps: int) -> np.ndarray:
    """Reference: integrate one step at a time."""
    n, dt = library.size, library.dt_s
    x, y, th = np.full(n, robot.x_m), np.full(n, robot.y_m), np.full(n, robot.theta_rad)
    v, w = np.full(n, robot.v_mps), np.full(n, robot.omega_radps)
    rows = [np.stack([x, y, th, v, w], axis=1)]
    for t in range(steps):
        seg = min(t // library.steps_per_primitive, library.v_targets.shape[1] - 1)
        v1 = v + np.clip(library.v_targets[:, seg] - v, -limits.a_brake_mps2 * dt, limits.a_max_mps2 * dt)
        dw = limits.omega_acc_max_radps2 * dt
        w1 = w + np.clip(library.omega_targets[:, seg] - w, -dw, dw)
        th1 = th + 0.5 * (w + w1) * dt
        x = x + 0.5 * (v + v1) * np.cos(0.5 * (th + th1)) * dt
        y = y + 0.5 * (v + v1) * np.sin(0.5 * (th + th1)) * dt
        v, w, th = v1, w1, th1
        rows.append(np.stack([x, y, th, v, w], axis=1))
    return np.stack(rows, axis=1)


@settings(max_examples=30, deadline=None)
@given(v0=st.floats(0.0, 3.5), w0=st.floats(-2.0, 2.0), a_brake=st.floats(0.5, 4.0))
def test_closed_form_rollout_equals_stepwise_integration(v0: float, w0: float, a_brake: float) -> None:
    params = PlannerParams(a_brake_mps2=a_brake)
    limits = Limits.from_params(params, 3.0)
    library = build_library(params, limits)
    robot = RobotState(3.0, 0.2, 0.3, v0, w0)
    np.testing.assert_allclose(
        rollout(library, robot, limits, params.horizon_steps),
        _stepwise(library, robot, limits, params.horizon_steps),
        atol=1e-9,
    )


def test_prefix_subset_keeps_groups_consistent() -> None:
    params = PlannerParams()
    library = build_library(params, Limits.from_params(params, 3.0))
    full = library.shared_prefix
    rows = np.arange(3, library.size, 4)
    sub = full.subset(rows)
    assert sub.group.shape == rows.shape
    # Members of a subset group share the full group, and each representative is a member.
    for g, rep in enumerate(sub.representative):
        members = rows[sub.group == g]
        assert np.all(full.group[members] == full.group[rows[rep]])


# -- rollouts commute with rigid motions of the start pose and mirror with it -------

PARAMS = PlannerParams(first_turn_levels=5)
LIMITS = Limits.from_params(PARAMS, 2.0)
LIBRARY = build_library(PARAMS, LIMITS)
finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(x=finite, y=finite, th=st.floats(-np.pi, np.pi), v=st.floats(0.0, 2.5),
       w=st.floats(-1.5, 1.5), dx=finite, dy=finite, phi=st.floats(-np.pi, np.pi))
def test_rollouts_commute_with_rigid_motions(x: float, y: float, th: float, v: float, w: float,
                                             dx: float, dy: float, phi: float) -> None:
    steps = PARAMS.horizon_steps
    base = rollout(LIBRARY, RobotState(x, y, th, v, w), LIMITS, steps)
    c, s = np.cos(phi), np.sin(phi)
    moved_x, moved_y = c * x - s * y + dx, s * x + c * y + dy
    moved = rollout(LIBRARY, RobotState(moved_x, moved_y, th + phi, v, w), LIMITS, steps)
    expect_x = c * base[..., X] - s * base[..., Y] + dx
    expect_y = s * base[..., X] + c * base[..., Y] + dy
    np.testing.assert_allclose(moved[..., X], expect_x, atol=1e-7)
    np.testing.assert_allclose(moved[..., Y], expect_y, atol=1e-7)
    np.testing.assert_allclose(moved[..., THETA], base[..., THETA] + phi, atol=1e-9)
    np.testing.assert_array_equal(moved[..., V], base[..., V])
    np.testing.assert_array_equal(moved[..., OMEGA], base[..., OMEGA])


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.0, 2.5), w=st.floats(-1.5, 1.5))
def test_mirrored_start_gives_mirrored_candidates(v: float, w: float) -> None:
    steps = PARAMS.horizon_steps
    left = rollout(LIBRARY, RobotState(0.0, 0.0, 0.0, v, w), LIMITS, steps)
    right = rollout(LIBRARY, RobotState(0.0, 0.0, 0.0, v, -w), LIMITS, steps)
    # The library's turn levels are symmetric, so the mirrored fan is the same set of paths.
    ends = left[:, -1, [X, Y]]
    mirrored = right[:, -1, [X, Y]] * np.array([1.0, -1.0])
    gap = np.linalg.norm(ends[:, None, :] - mirrored[None, :, :], axis=-1)
    assert gap.min(axis=1).max() < 1e-6 and gap.min(axis=0).max() < 1e-6
