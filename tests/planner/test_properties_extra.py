"""More property tests (hypothesis) for CVaR, rollouts and collision risk.

``test_risk.py`` and ``test_primitives.py`` check CVaR against its definition
and every rollout against the limits. Here: CVaR is a coherent risk measure
(Majumdar & Pavone, "How Should a Robot Assess Risk?", 2017: translation
equivariant, positively homogeneous, monotone, subadditive) and depends only
on the sample distribution; rollouts commute with rigid motions of the start
pose; collision and unseen-human risks stay probabilities and shrink as the
risk level alpha grows.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.config import PlannerParams
from planner.primitives import OMEGA, THETA, Limits, V, X, Y, build_library, rollout
from planner.risk import cvar, human_collision_probs, unseen_risk
from planner.state import RobotState

sizes = st.integers(1, 40)
alphas = st.floats(0.01, 1.0)
finite = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def loss_pairs(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    n = draw(sizes)
    a = draw(arrays(np.float64, n, elements=finite))
    b = draw(arrays(np.float64, n, elements=finite))
    return a, b


@given(loss_pairs(), alphas, finite)
def test_cvar_is_translation_equivariant(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                         shift: float) -> None:
    values, _ = pair
    assert cvar(values + shift, alpha) == pytest.approx(cvar(values, alpha) + shift, abs=1e-9)


@given(loss_pairs(), alphas, st.floats(0.0, 20.0))
def test_cvar_is_positively_homogeneous(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                        scale: float) -> None:
    values, _ = pair
    assert cvar(scale * values, alpha) == pytest.approx(scale * cvar(values, alpha), abs=1e-8)


@given(loss_pairs(), alphas)
def test_cvar_is_monotone(pair: tuple[np.ndarray, np.ndarray], alpha: float) -> None:
    a, b = pair
    worse = np.maximum(a, b)
    assert cvar(a, alpha) <= cvar(worse, alpha) + 1e-9


@given(loss_pairs(), alphas)
def test_cvar_is_subadditive(pair: tuple[np.ndarray, np.ndarray], alpha: float) -> None:
    a, b = pair
    assert cvar(a + b, alpha) <= cvar(a, alpha) + cvar(b, alpha) + 1e-8


@given(loss_pairs(), alphas, st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_cvar_depends_only_on_the_distribution(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                               copies: int, seed: int) -> None:
    values, _ = pair
    shuffled = np.random.default_rng(seed).permutation(values)
    assert cvar(shuffled, alpha) == pytest.approx(cvar(values, alpha), abs=1e-9)
    # Every sample repeated k times is the same distribution, so the same CVaR.
    assert cvar(np.repeat(values, copies), alpha) == pytest.approx(cvar(values, alpha), abs=1e-8)


@given(arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(1, 5), st.integers(1, 20)),
              elements=finite), alphas)
def test_cvar_along_an_axis_equals_cvar_of_each_slice(values: np.ndarray, alpha: float) -> None:
    along = cvar(values, alpha, axis=1)
    for i in range(values.shape[0]):
        for k in range(values.shape[2]):
            assert along[i, k] == pytest.approx(cvar(values[i, :, k], alpha), abs=1e-9)


# -- rollouts ------------------------------------------------------------------------

PARAMS = PlannerParams(first_turn_levels=5)
LIMITS = Limits.from_params(PARAMS, 2.0)
LIBRARY = build_library(PARAMS, LIMITS)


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


# -- collision risks --------------------------------------------------------------------


@st.composite
def scenes(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n, h, s, t = draw(st.integers(1, 12)), draw(st.integers(1, 3)), draw(st.integers(1, 12)), 8
    cand = np.cumsum(rng.normal(0.3, 0.2, size=(n, t, 2)), axis=1)
    humans = rng.uniform(-1.0, 4.0, size=(h, 1, 1, 2)) + np.cumsum(
        rng.normal(0.0, 0.2, size=(h, s, t, 2)), axis=2)
    speeds = rng.uniform(0.0, 3.0, size=(n, t))
    return cand, humans, speeds


@settings(max_examples=40, deadline=None)
@given(scenes(), alphas, alphas)
def test_human_collision_probabilities_are_bounded_and_grow_as_alpha_shrinks(
    scene: tuple[np.ndarray, np.ndarray, np.ndarray], a: float, b: float
) -> None:
    cand, humans, _ = scene
    contact = np.full(humans.shape[0], 0.55)
    lo, hi = sorted((a, b))
    p_lo = human_collision_probs(cand, humans, contact, 0.5, lo)
    p_hi = human_collision_probs(cand, humans, contact, 0.5, hi)
    assert p_lo.shape == (cand.shape[0], humans.shape[0])
    assert np.all((p_lo >= 0.0) & (p_lo <= 1.0 + 1e-9))
    assert np.all(p_lo >= p_hi - 1e-6)


@settings(max_examples=40, deadline=None)
@given(scenes(), alphas, st.floats(0.0, 0.5))
def test_unseen_risk_is_cvar_minus_tolerance_and_slower_is_never_riskier(
    scene: tuple[np.ndarray, np.ndarray, np.ndarray], alpha: float, eps: float
) -> None:
    cand, humans, speeds = scene
    psi = humans.reshape(-1, humans.shape[2], 2)
    rho, risk = unseen_risk(cand, speeds, psi, 0.55, 0.5, 3.0, 1.5, 0.1, alpha, eps)
    assert np.all(risk >= -1e-12)
    np.testing.assert_allclose(rho, np.maximum(0.0, risk - eps), atol=1e-12)
    _, slower = unseen_risk(cand, 0.5 * speeds, psi, 0.55, 0.5, 3.0, 1.5, 0.1, alpha, eps)
    assert np.all(slower <= risk + 1e-6)
