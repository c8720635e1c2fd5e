"""The fast path (compiled, distance-pruned) gives the numpy reference's commands and candidate costs.

``planner.fast.base.backend("numpy")`` runs the reference path in the same
process; the test scenes are the golden set's recorded observations (hallway
scenarios with walls, doors and corners), the benchmark's standard scene and
variants of it (a turning, braking robot; no humans). Tolerance: 1e-6
relative plus 1e-9 absolute on every cost term of every candidate (on this
machine the two paths agree to the bit).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.scenes import standard_scene
from experiments import golden
from planner.closest_approach import reachable
from planner.config import PlannerParams
from planner.critics.observed_humans import human_risk_terms
from planner.fast import base as kernels
from planner.peek_pass import PeekPassPlanner, make_nopeek_planner, make_peek_planner
from planner.state import Observation, RobotState

pytestmark = pytest.mark.skipif(not kernels.compiled(), reason="the fast path is not selected (numba missing or off)")

RTOL, ATOL = 1e-6, 1e-9


def _scenes() -> list[Observation]:
    rng = np.random.default_rng(3)
    scenes = golden.load_observations()[::10]
    for k in range(3):
        scenes.append(standard_scene(20, rng, 0.1 * k))
    moving = standard_scene(20, rng, 0.5)
    scenes.append(dataclasses.replace(moving, robot=RobotState(10.0, -0.6, 0.2, 1.3, -0.4)))
    scenes.append(dataclasses.replace(moving, tracks=(), time_s=0.7))
    return scenes


def _compare(fast: PeekPassPlanner, ref: PeekPassPlanner, scenes: list[Observation]) -> int:
    """Scenes on which both paths chose the same command with the same terms (every scene, or it fails)."""
    compared = 0
    for obs in scenes:
        got = fast.plan(obs)
        with kernels.backend("numpy"):
            want = ref.plan(obs)
        assert got.command == want.command, obs.time_s
        assert got.maneuver == want.maneuver
        assert set(fast.last_terms) == set(ref.last_terms)
        for name, values in fast.last_terms.items():
            np.testing.assert_allclose(values, ref.last_terms[name], rtol=RTOL, atol=ATOL, err_msg=name)
        compared += 1
    return compared


@pytest.mark.parametrize("failsafe", [1, 0])
def test_peek_chooses_the_same_commands_with_the_same_costs_on_either_path(failsafe: int) -> None:
    """With the fail-safe (its field and test compiled too) and without it: in the benchmark
    scenes (2 m/s, 2 m behind a walker) it admits no candidate and no critic scores any, so
    without it every critic is compared on every candidate."""
    scenes = _scenes()
    assert len(scenes) >= 25
    assert _compare(make_peek_planner(failsafe=failsafe), make_peek_planner(failsafe=failsafe), scenes) == len(scenes)


def test_nopeek_and_a_finer_tree_agree_too() -> None:
    scenes = _scenes()[::4]
    assert _compare(make_nopeek_planner(), make_nopeek_planner(), scenes) == len(scenes)
    assert _compare(make_nopeek_planner(failsafe=0), make_nopeek_planner(failsafe=0), scenes) == len(scenes)
    finer = {"first_turn_levels": 9, "branch_turn_levels": 7, "psi_samples": 512, "reveal_check_steps": 3}
    assert _compare(make_peek_planner(**finer), make_peek_planner(**finer), scenes) == len(scenes)


@pytest.mark.parametrize("weight_scale", [1.0, 1.5, None])  # None: unweighted; 1.5: weights above 1
@pytest.mark.parametrize("alpha_coll", [0.2, 0.33, 1.0])
def test_the_fused_human_risk_matches_the_reference_and_prunes_far_samples(
    weight_scale: float | None, alpha_coll: float
) -> None:
    planner = make_peek_planner(failsafe=0)  # the fail-safe admits no candidate in this scene
    ctx = planner.build_context(standard_scene(20, np.random.default_rng(5), 0.0))
    flat = ctx.samples_W.reshape(-1, ctx.samples_W.shape[2], 2)
    contact = np.array([ctx.robot_radius_m + t.radius_m for t in ctx.tracks])
    contact[::3] += 0.1  # two contact distances: the reference groups humans by them
    band = PlannerParams().human_band_m
    kept = reachable(ctx.free_xy, flat, float(contact.max()) + band)
    assert 0 < kept.size < flat.shape[0]  # the scene has samples the pruning drops, and some it keeps
    weights = {}
    if weight_scale is not None:
        speed = np.clip(ctx.free_speed_mps / ctx.v_max_mps, 0.0, 1.0) ** 2
        weights = {
            "band_weight": weight_scale * np.maximum(0.2, speed),
            "human_weight": np.linspace(0.0, 1.0, contact.size),
        }
    args = (ctx.free_xy, ctx.samples_W, contact, band, alpha_coll, ctx.prefix)
    got = human_risk_terms(*args, alpha_contact=0.5, **weights)
    with kernels.backend("numpy"):
        want = human_risk_terms(*args, alpha_contact=0.5, **weights)
    assert (want[0] > 0).sum() > 100 and (want[1] > 0).sum() > 10  # conflicts and contacts, not just zeros
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=RTOL, atol=ATOL)


def test_the_backend_switch_restores_the_previous_backend_and_rejects_unknown_names() -> None:
    before = kernels.BACKEND
    with kernels.backend("numpy"):
        assert not kernels.compiled()
    assert kernels.BACKEND == before
    with pytest.raises(ValueError, match="numba, numpy"):
        with kernels.backend("torch"):
            pass


def test_the_last_two_history_rows_are_those_of_the_full_histories() -> None:
    from planner.peek_pass import _histories, _last_two_rows

    rng = np.random.default_rng(5)
    base = standard_scene(6, rng, 0.0)
    tracks = []
    for k, track in enumerate(base.tracks):
        rows = int(rng.integers(1, 12))
        history_dt = (0.1, 0.05, 0.2, 1.0 / 30.0, 0.1, 0.0)[k % 6]
        tracks.append(dataclasses.replace(track, history_W=rng.normal(size=(rows, 2)) * 5.0, history_dt_s=history_dt))
    obs = dataclasses.replace(base, tracks=tuple(tracks))
    for dt_s in (0.1, 0.05):
        np.testing.assert_array_equal(_last_two_rows(obs, dt_s), _histories(obs, dt_s)[:, -2:])


def test_the_compiled_unexplained_laser_test_is_the_numpy_one() -> None:
    from planner.fast import mapping as fast_mapping

    rng = np.random.default_rng(9)
    hits = rng.uniform(-5.0, 5.0, size=(700, 2))
    centres = rng.uniform(-5.0, 5.0, size=(6, 2))
    radius2 = rng.uniform(0.1, 1.5, size=6) ** 2
    hits[0] = centres[2] + [np.sqrt(radius2[2]), 0.0]  # on the circle: not farther
    d2 = ((hits[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    expected = np.all(d2 > radius2[None, :], axis=1)
    got = fast_mapping.far_from_all(hits, centres, radius2)
    np.testing.assert_array_equal(got, expected)
    assert 0 < got.sum() < hits.shape[0]


@pytest.mark.parametrize("with_clearance", [True, False])
def test_the_compiled_new_obstacle_cells_are_the_numpy_ones(with_clearance: bool) -> None:
    """``planner.mapping``'s hit filter: the same cells (as a set) on either path, hits outside the
    window, on its edges, not finite, near a track and next to a known wall included."""
    from planner.mapping import _new_obstacle_cells
    from planner.state import GridSpec, HumanTrack

    rng = np.random.default_rng(11)
    grid = GridSpec(1.0, -1.5, 0.05, 60, 90)
    occupied = rng.random((grid.rows, grid.cols)) < 0.3
    clearance = rng.uniform(0.0, 0.2, size=(grid.rows, grid.cols)) if with_clearance else None
    hits = rng.uniform([0.5, -2.0], [6.0, 2.0], size=(900, 2))
    hits[:4] = [[1.0, -1.5], [1.0 + 90 * 0.05, 0.0], [np.nan, 0.0], [np.inf, 1e300]]
    centres = rng.uniform([1.0, -1.5], [5.5, 1.5], size=(3, 2))
    tracks = tuple(HumanTrack(k, c, np.zeros(2), c[None, :], 0.1) for k, c in enumerate(centres))
    obs = dataclasses.replace(standard_scene(0, rng, 0.0), laser_W=hits, tracks=tracks)
    got = _new_obstacle_cells(obs, grid, occupied, clearance, 0.05, 0.25)
    with kernels.backend("numpy"), np.errstate(invalid="ignore", over="ignore"):
        want = _new_obstacle_cells(obs, grid, occupied, clearance, 0.05, 0.25)
    assert set(zip(*got, strict=True)) == set(zip(*want, strict=True))
    assert 0 < len(want[0]) < hits.shape[0]
