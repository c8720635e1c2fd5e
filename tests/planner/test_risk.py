"""CVaR, hypothetical humans and the unseen-human risk (pairwise kernels: test_closest_approach.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.risk import cvar, sample_hypothetical_humans, unseen_risk

losses = arrays(np.float64, st.integers(1, 60), elements=st.floats(0.0, 10.0, allow_nan=False))
alphas = st.floats(0.001, 1.0)


@given(losses)
def test_cvar_at_alpha_one_is_the_mean(values: np.ndarray) -> None:
    assert cvar(values, 1.0) == pytest.approx(values.mean(), rel=1e-9, abs=1e-12)


@given(losses, alphas, alphas)
def test_cvar_does_not_increase_with_alpha(values: np.ndarray, a: float, b: float) -> None:
    lo, hi = min(a, b), max(a, b)
    assert cvar(values, hi) <= cvar(values, lo) + 1e-9


@given(losses, alphas)
def test_cvar_lies_between_mean_and_max(values: np.ndarray, alpha: float) -> None:
    c = cvar(values, alpha)
    assert values.mean() - 1e-9 <= c <= values.max() + 1e-9


@given(losses, alphas)
def test_cvar_matches_rockafellar_uryasev_minimisation(values: np.ndarray, alpha: float) -> None:
    # min_z z + E[(L - z)+] / alpha is attained at one of the samples.
    ru = min(z + np.maximum(values - z, 0.0).mean() / alpha for z in values)
    assert cvar(values, alpha) == pytest.approx(ru, rel=1e-7, abs=1e-9)


def test_cvar_reduces_along_an_axis_and_refuses_bad_alpha() -> None:
    x = np.array([[0.0, 1.0, 2.0, 3.0], [4.0, 4.0, 4.0, 4.0]])
    np.testing.assert_allclose(cvar(x, 0.5, axis=1), [2.5, 4.0])
    with pytest.raises(ValueError, match="alpha"):
        cvar(x, 0.0)


def test_hypothetical_humans_start_on_the_frontier_and_move_inward() -> None:
    frontier = np.array([[5.0, 0.0], [5.0, 0.5]])
    normal = np.array([[-1.0, 0.0], [-1.0, 0.0]])
    psi = sample_hypothetical_humans(frontier, normal, 200, 1.5, 0.3, 0.5, 30, 0.1, 0.05, np.random.default_rng(0))
    assert psi.shape == (200, 30, 2)
    step = psi[:, 1] - psi[:, 0]
    speed = np.linalg.norm(step, axis=1) / 0.1
    assert np.all(speed <= 1.5 + 1e-9) and np.all(speed >= 0.45 - 1e-9)
    assert np.all(step[:, 0] < 0.0)  # into the seen side (-x)
    assert sample_hypothetical_humans(np.zeros((0, 2)), np.zeros((0, 2)), 10, 1.5, 0.3, 0.5, 30, 0.1, 0.05, np.random.default_rng(0)).shape == (0, 30, 2)


def test_unseen_risk_grows_with_the_robot_speed_at_the_conflict() -> None:
    t = 30
    # One hypothetical human standing on the robot's straight path 2 m ahead.
    psi = np.tile(np.array([2.0, 0.0]), (1, t, 1))
    times = 0.1 * np.arange(1, t + 1)
    speeds = np.array([0.0, 0.5, 1.5, 3.0])
    cand_xy = np.stack([np.stack([s * times, np.zeros(t)], axis=1) for s in [0.0, 0.5, 1.5, 3.0]])
    cand_v = np.repeat(speeds[:, None], t, axis=1)
    rho, risk = unseen_risk(cand_xy, cand_v, psi, 0.55, 0.5, 3.0, 1.0, 0.1, 1.0, 0.0)
    assert risk[0] == 0.0
    assert np.all(np.diff(risk) > 0.0)
    rho_eps, _ = unseen_risk(cand_xy, cand_v, psi, 0.55, 0.5, 3.0, 1.0, 0.1, 1.0, 0.05)
    np.testing.assert_allclose(rho_eps, np.maximum(0.0, risk - 0.05))
