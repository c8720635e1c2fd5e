"""CVaR (its definition and coherence), hypothetical humans, and the human and unseen-human risks.

Pairwise closest-approach kernels: test_closest_approach.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.config import PlannerParams
from planner.critics.observed_humans import human_risk_terms
from planner.critics.unseen_space import unseen_risk
from planner.risk import cvar, sample_hypothetical_humans, stop_at_walls
from planner.state import GridSpec, RobotState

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


def _wall_at_x3() -> tuple[GridSpec, np.ndarray]:
    """A 10 m x 4 m grid (0.05 m cells) with a one-cell wall across it at x = 3.0 .. 3.05 m."""
    grid = GridSpec(0.0, -2.0, 0.05, 80, 200)
    occupied = np.zeros((grid.rows, grid.cols), dtype=bool)
    occupied[:, 60] = True
    return grid, occupied


def test_hypothetical_humans_stop_at_a_wall_and_stay_in_the_sample() -> None:
    frontier = np.array([[5.0, 0.0], [5.0, 0.5]])
    normal = np.array([[-1.0, 0.0], [-1.0, 0.0]])
    grid, occupied = _wall_at_x3()
    args = (frontier, normal, 200, 1.5, 0.3, 0.5, 30, 0.1, 0.05)
    free = sample_hypothetical_humans(*args, np.random.default_rng(0))
    walled = sample_hypothetical_humans(*args, np.random.default_rng(0), walls=[(grid, occupied)])
    assert walled.shape == free.shape == (200, 30, 2)  # no sample dropped
    crossing = (free[:, :, 0] < 3.05).any(axis=1)
    assert 20 < crossing.sum() < 180  # the scene has both kinds
    # the ones that never reach the wall are untouched
    np.testing.assert_array_equal(walled[~crossing], free[~crossing])
    # the others stop just before it and stay there for the rest of the horizon
    assert np.all(walled[:, :, 0] >= 3.05)
    stopped = walled[crossing]
    assert np.all(stopped[:, -1, 0] < 3.05 + 0.05)
    early = free[:, -2, 0] < 3.05  # these reached the wall before the last step
    assert early.sum() > 10
    np.testing.assert_array_equal(walled[early, -1], walled[early, -2])
    row, col = grid.world_to_cell(walled)
    assert not occupied[row, col].any()


def test_a_stopped_hypothetical_human_costs_nothing_beyond_the_wall() -> None:
    """The CVaR keeps every sample: stopped ones still count, with the loss they have."""
    t = 30
    times = 0.1 * np.arange(1, t + 1)
    grid, occupied = _wall_at_x3()
    start = np.array([[5.0, 0.0], [5.0, 0.0]])
    # two humans walking -x at 1.5 m/s; the robot drives +y at x = 1.5 m, behind the wall
    path = start[:, None, :] + np.array([-1.5, 0.0])[None, None, :] * times[None, :, None]
    cand_xy = np.stack([np.full(t, 1.5), -1.5 + 1.0 * times], axis=1)[None]
    cand_v = np.full((1, t), 1.0)
    args = (cand_xy, cand_v)
    rest = (0.55, 0.3, 3.0, 1.0, 0.1, 1.0, 0.0)
    _, through = unseen_risk(*args, path, *rest)
    stopped = stop_at_walls(start, path, [(grid, occupied)])
    _, blocked = unseen_risk(*args, stopped, *rest)
    assert stopped.shape == path.shape
    assert through[0] > 0.0 and blocked[0] == 0.0


def test_the_planners_psi_never_enters_a_wall() -> None:
    from planner.peek_pass import PeekPassPlanner
    from planner.synthetic import Walker, hallway_observation

    # a slow walker ahead hides a cone of the hallway; Psi comes out of it towards the walls
    obs = hallway_observation(RobotState(2.0, 0.0, 0.0, 1.0, 0.0), (Walker(4.0, 0.0, 0.5),), goal_x_m=40.0)
    params = PlannerParams(psi_spread_rad=1.5)
    plan = PeekPassPlanner(params).plan(obs)
    assert plan.psi_W is not None and plan.psi_W.shape == (params.psi_samples, params.horizon_steps, 2)
    row, col = obs.grid.world_to_cell(plan.psi_W)
    assert not np.asarray(obs.static_occupied)[row, col].any()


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


# -- CVaR is a coherent risk measure (Majumdar & Pavone, "How Should a Robot Assess Risk?",
# 2017: translation equivariant, positively homogeneous, monotone, subadditive) and depends
# only on the sample distribution -----------------------------------------------------

pair_sizes = st.integers(1, 40)
coherent_alphas = st.floats(0.01, 1.0)
finite = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def loss_pairs(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    n = draw(pair_sizes)
    a = draw(arrays(np.float64, n, elements=finite))
    b = draw(arrays(np.float64, n, elements=finite))
    return a, b


@given(loss_pairs(), coherent_alphas, finite)
def test_cvar_is_translation_equivariant(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                         shift: float) -> None:
    values, _ = pair
    assert cvar(values + shift, alpha) == pytest.approx(cvar(values, alpha) + shift, abs=1e-9)


@given(loss_pairs(), coherent_alphas, st.floats(0.0, 20.0))
def test_cvar_is_positively_homogeneous(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                        scale: float) -> None:
    values, _ = pair
    assert cvar(scale * values, alpha) == pytest.approx(scale * cvar(values, alpha), abs=1e-8)


@given(loss_pairs(), coherent_alphas)
def test_cvar_is_monotone(pair: tuple[np.ndarray, np.ndarray], alpha: float) -> None:
    a, b = pair
    worse = np.maximum(a, b)
    assert cvar(a, alpha) <= cvar(worse, alpha) + 1e-9


@given(loss_pairs(), coherent_alphas)
def test_cvar_is_subadditive(pair: tuple[np.ndarray, np.ndarray], alpha: float) -> None:
    a, b = pair
    assert cvar(a + b, alpha) <= cvar(a, alpha) + cvar(b, alpha) + 1e-8


@given(loss_pairs(), coherent_alphas, st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_cvar_depends_only_on_the_distribution(pair: tuple[np.ndarray, np.ndarray], alpha: float,
                                               copies: int, seed: int) -> None:
    values, _ = pair
    shuffled = np.random.default_rng(seed).permutation(values)
    assert cvar(shuffled, alpha) == pytest.approx(cvar(values, alpha), abs=1e-9)
    # Every sample repeated k times is the same distribution, so the same CVaR.
    assert cvar(np.repeat(values, copies), alpha) == pytest.approx(cvar(values, alpha), abs=1e-8)


@given(arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(1, 5), st.integers(1, 20)),
              elements=finite), coherent_alphas)
def test_cvar_along_an_axis_equals_cvar_of_each_slice(values: np.ndarray, alpha: float) -> None:
    along = cvar(values, alpha, axis=1)
    for i in range(values.shape[0]):
        for k in range(values.shape[2]):
            assert along[i, k] == pytest.approx(cvar(values[i, :, k], alpha), abs=1e-9)


# -- collision risks stay probabilities and shrink as alpha grows ---------------------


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
@given(scenes(), coherent_alphas, coherent_alphas)
def test_human_collision_probabilities_are_bounded_and_grow_as_alpha_shrinks(
    scene: tuple[np.ndarray, np.ndarray, np.ndarray], a: float, b: float
) -> None:
    cand, humans, _ = scene
    contact = np.full(humans.shape[0], 0.55)
    lo, hi = sorted((a, b))
    p_lo = human_risk_terms(cand, humans, contact, 0.5, lo)[0]
    p_hi = human_risk_terms(cand, humans, contact, 0.5, hi)[0]
    assert p_lo.shape == (cand.shape[0], humans.shape[0])
    assert np.all((p_lo >= 0.0) & (p_lo <= 1.0 + 1e-9))
    assert np.all(p_lo >= p_hi - 1e-6)


@settings(max_examples=40, deadline=None)
@given(scenes(), coherent_alphas, st.floats(0.0, 0.5))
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
