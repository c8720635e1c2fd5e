"""Pairwise closest approach: pruned and prefix-shared losses equal brute force; the hit kernel."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.closest_approach import hit_kernel, pairwise_max_loss, pairwise_min_d2
from planner.config import PlannerParams
from planner.primitives import Limits, build_library, rollout
from planner.state import RobotState


def _brute(cand: np.ndarray, other: np.ndarray, contact: float, band: float, weight: np.ndarray | None) -> np.ndarray:
    d2 = ((cand[:, None] - other[None]) ** 2).sum(-1)  # (N, M, T)
    val = hit_kernel(d2, contact, band)
    if weight is not None:
        val = val * weight[:, None, :]
    return val.max(axis=-1)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.booleans())
def test_pruned_pair_losses_equal_brute_force(seed: int, weighted: bool) -> None:
    rng = np.random.default_rng(seed)
    n, m, t = 13, 11, 17
    cand = np.cumsum(rng.normal(0, 0.3, (n, t, 2)), axis=1)
    other = np.cumsum(rng.normal(0, 0.3, (m, t, 2)), axis=1) + rng.normal(0, 1.0, (m, 1, 2))
    weight = rng.uniform(0, 1, (n, t)) if weighted else None
    got = pairwise_max_loss(cand, other, 0.55, 0.5, weight=weight, chunk=7)
    np.testing.assert_allclose(got, _brute(cand, other, 0.55, 0.5, weight), atol=1e-3)


def test_hit_kernel_is_one_at_contact_and_zero_past_the_band() -> None:
    d = np.array([0.0, 0.5, 0.55, 0.8, 1.05, 2.0])
    k = hit_kernel(d**2, 0.55, 0.5)
    assert k[0] == 1.0 and k[2] == pytest.approx(1.0)
    assert 0.0 < k[3] < 1.0
    assert k[4] == pytest.approx(0.0) and k[5] == 0.0



def test_shared_prefix_gives_the_same_losses_as_evaluating_every_candidate() -> None:
    params = PlannerParams()
    limits = Limits.from_params(params, 3.0)
    library = build_library(params, limits)
    states = rollout(library, RobotState(0.0, -0.7, 0.05, 1.5, 0.1), limits, params.horizon_steps)
    xy, speed = states[:, 1:, :2], states[:, 1:, 3]
    rng = np.random.default_rng(4)
    other = rng.uniform([0.0, -1.5], [8.0, 1.5], (60, 1, 2)) + np.cumsum(rng.normal(0, 0.1, (60, 30, 2)), axis=1)
    weight = (speed / 3.0) ** 2
    prefix = library.shared_prefix
    assert prefix.representative.size < library.size / 5
    np.testing.assert_allclose(pairwise_min_d2(xy, other, prefix), pairwise_min_d2(xy, other), atol=1e-4)
    np.testing.assert_allclose(
        pairwise_max_loss(xy, other, 0.55, 0.5, weight=weight, prefix=prefix),
        pairwise_max_loss(xy, other, 0.55, 0.5, weight=weight),
        atol=1e-5,
    )
    np.testing.assert_allclose(
        pairwise_max_loss(xy, other, 0.55, 0.5, weight=weight), _brute(xy, other, 0.55, 0.5, weight), atol=1e-3
    )

