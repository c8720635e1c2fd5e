"""The distilled guard's compiled paths: what they approximate of peek's values, and by how much.

The guard (``planner.distilled.planner.DistilledPlanner._guard``) builds the tick context of the
policy's subtree with ``guard_approximations``: the pair terms' closest approach comes from
one compiled float64 loop (``planner.closest_approach.closest_approach_pruned``) and the hidden
Psi's nearest seen cell from ``planner.edt_kernels``. These tests hold the guard's risk terms
to peek's own on the same subtree, on the golden observations and the bench scene.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.scenes import standard_scene
from experiments import golden
from planner.closest_approach import closest_approach_parts, closest_approach_pruned, reachable
from planner.critics.base import TickContext
from planner.critics.observed_humans import observed_human_risk
from planner.critics.visibility_rho import unseen_psi, visibility_rho
from planner.distilled.planner import make_distilled_planner
from planner.state import Observation

#: The guard's squared distances are float64, the reference's float32 (|c|^2 - 2 c.o + |o|^2).
D2_ATOL_M2 = 1e-4
#: Risk terms (CVaRs of kernel losses in [0, 1]) may move by the kernel's change at that rounding.
RISK_ATOL = 1e-4


def _observations() -> list[Observation]:
    obs = golden.load_observations()[::20]
    return obs + [standard_scene(20, np.random.default_rng(k), 0.1 * k) for k in range(3)]


def _contexts(obs: Observation, choice: int) -> tuple[TickContext, TickContext]:
    # Without the fail-safe: in the benchmark scene (2 m/s, 2 m behind a walker) it admits no
    # candidate, and the approximations are compared over the candidates the critics score.
    planner = make_distilled_planner(failsafe=0)
    params = planner.params
    library, v_max = planner._tick_library(obs, params)
    rows = planner._subtree(library, params, v_max, choice)
    reference = planner.build_context(obs, params, rows=rows)
    guard = planner.build_context(obs, params, rows=rows, guard_approximations=True)
    return reference, guard


def test_the_compiled_pair_search_keeps_the_same_trajectories_at_close_distances() -> None:
    obs = standard_scene(20, np.random.default_rng(0), 0.0)
    reference, _ = _contexts(obs, 31)
    cand = reference.free_xy
    flat = reference.samples_W.reshape(-1, reference.samples_W.shape[2], 2)
    reach = 0.55 + reference.params.human_band_m
    kept_ref = reachable(cand, flat, reach)
    rest_ref, shared_ref, k_ref = closest_approach_parts(cand, flat[kept_ref], reference.prefix)
    kept, (rest, shared, k) = closest_approach_pruned(cand, flat, reach, reference.prefix)
    assert kept_ref.size > 0 and k == k_ref > 0
    np.testing.assert_array_equal(kept, kept_ref)
    np.testing.assert_allclose(rest, rest_ref, atol=D2_ATOL_M2)
    assert shared is not None and shared_ref is not None
    np.testing.assert_allclose(shared, shared_ref, atol=D2_ATOL_M2)
    assert rest.dtype == rest_ref.dtype == np.float32


@pytest.mark.parametrize("choice", [10, 26, 31])
def test_the_guard_risk_terms_are_peeks_on_the_same_subtree(choice: int) -> None:
    """Same samples, same Psi: the observed-human terms and rho agree within the rounding."""
    compared = 0
    for obs in _observations():
        if obs.goal_W is None:
            continue
        reference, guard = _contexts(obs, choice)
        np.testing.assert_array_equal(guard.samples_W, reference.samples_W)
        np.testing.assert_array_equal(guard.p_static, reference.p_static)
        ref_h, got_h = observed_human_risk(reference), observed_human_risk(guard)
        np.testing.assert_allclose(got_h.p_coll, ref_h.p_coll, atol=RISK_ATOL)
        np.testing.assert_allclose(got_h.p_contact, ref_h.p_contact, atol=RISK_ATOL)
        # The guard's Psi draw may aim tied walkers differently: score the reference's Psi.
        guard._memo[unseen_psi] = reference.shared(unseen_psi)
        np.testing.assert_allclose(visibility_rho(guard).rho, visibility_rho(reference).rho, atol=RISK_ATOL)
        compared += 1
    assert compared >= 10


def test_the_guard_map_has_no_frontier_and_peeks_has_one() -> None:
    obs = standard_scene(20, np.random.default_rng(0), 0.0)
    reference, guard = _contexts(obs, 31)
    assert reference.local.frontier_W.shape[0] > 0
    assert guard.local.frontier_W.shape == (0, 2) and guard.local.frontier_normal_W.shape == (0, 2)
    np.testing.assert_array_equal(guard.local.unknown, reference.local.unknown)
    np.testing.assert_array_equal(guard.local.cost, reference.local.cost)


def test_the_guard_builds_its_context_with_its_approximations() -> None:
    planner = make_distilled_planner()
    planner.defer_labels = frozenset()
    seen: list[bool] = []
    build = planner.build_context

    def spy(*args: object, **kwargs: object) -> TickContext:
        ctx = build(*args, **kwargs)  # type: ignore[arg-type]
        seen.append(ctx.guard_approximations)
        return ctx

    planner.build_context = spy  # type: ignore[method-assign]
    planner.plan(standard_scene(20, np.random.default_rng(0), 0.0))
    assert seen[0] is True  # the guard's; a fallback then builds peek's own
    assert all(flag is False for flag in seen[1:])


def test_a_refused_tick_predicts_once_and_the_next_observation_anew(monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.distilled.policy import GuardCaps
    from planner.prediction.cv import ConstantVelocityPredictor

    calls: list[int] = []
    compiled = ConstantVelocityPredictor.predict_compiled

    def counting(self: ConstantVelocityPredictor, *args: object) -> np.ndarray:
        calls.append(1)
        return compiled(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(ConstantVelocityPredictor, "predict_compiled", counting)
    planner = make_distilled_planner()
    planner.defer_labels = frozenset()
    planner.policy = dataclasses.replace(planner.policy, caps=GuardCaps(p_static=-1.0, p_human=-1.0, p_contact=-1.0, rho=-1.0))
    obs = standard_scene(20, np.random.default_rng(0), 0.0)
    first = planner.plan(obs)
    assert "distilled_context_ms" in first.extras  # the guard predicted, then refused
    assert first.extras["distilled_fallback"] == 1.0 and len(calls) == 1  # guard and fallback share it
    again = dataclasses.replace(obs)
    planner.plan(again)
    assert len(calls) == 2
    np.testing.assert_array_equal(first.predicted_W, make_distilled_planner().plan(obs).predicted_W)
