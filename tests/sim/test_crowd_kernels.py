"""The compiled crowd step equals the numpy reference bit for bit; the neighbour grid stays within its bound."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from planner.fast import base as kernels
from sim import crowd_grid, forces, steering
from sim.backend import SimBackend
from sim.crowd import Crowd
from sim.scenarios import make_scenario

pytestmark = pytest.mark.skipif(kernels.numba is None, reason="numba not installed")


def _twin(crowd: Crowd, kernels: str) -> Crowd:
    return Crowd(
        crowd.hallway, crowd.positions_W, crowd.directions, crowd.desired_speeds_mps, crowd.lane_y_m, crowd.radii_m,
        np.random.default_rng(7), crowd.params, crowd.respawn, crowd.routes, crowd.depart_s, kernels=kernels,
    )


def _drive(crowd: Crowd, start_W: np.ndarray, steps: int, dt_s: float = 0.05) -> None:
    """Step with the robot walking along the hallway at 1 m/s (it meets, pushes and passes people)."""
    v = np.array([1.0, 0.0])
    for k in range(steps):
        crowd.step(dt_s, start_W + v * dt_s * k, v, 0.3)


def _state(crowd: Crowd) -> list[np.ndarray]:
    return [crowd.positions_W, crowd.velocities_W, crowd.robot_deviation_W, crowd.total_accel_W, crowd.ids, crowd.active, crowd.aware]


@pytest.mark.parametrize(
    ("scenario", "steps"),
    [("hallway-50", 600), ("overtake", 400), ("laned", 300), ("doorways", 300), ("crossing", 300), ("blind-corner", 300)],
)
def test_compiled_crowd_steps_are_bit_identical_to_the_numpy_reference(scenario: str, steps: int) -> None:
    backend = SimBackend(make_scenario(scenario, seed=3))
    fast, ref = _twin(backend.crowd, "numba"), _twin(backend.crowd, "numpy")
    assert (fast.kernels, ref.kernels) == ("numba", "numpy")
    start = backend.robot.position_W.copy()
    _drive(fast, start, steps)
    _drive(ref, start, steps)
    for a, b in zip(_state(fast), _state(ref), strict=True):
        np.testing.assert_array_equal(a, b)  # tolerance 0: same floats
    assert fast.ids.max() == ref.ids.max()


def test_an_episode_gives_identical_metrics_with_either_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    from experiments.episode import run_episode

    fast = run_episode("overtake", "follow", seed=0).deterministic_metrics
    monkeypatch.setattr(kernels, "BACKEND", "numpy")
    ref = run_episode("overtake", "follow", seed=0).deterministic_metrics
    assert fast == ref


@pytest.mark.parametrize("length", [1, 5, 7, 8, 9, 51, 127, 128, 129, 300, 1001, 4097])
def test_row_sums_follow_numpys_pairwise_order(length: int) -> None:
    rng = np.random.default_rng(length)
    rows = rng.standard_normal((20, length)) * np.exp(rng.uniform(-20.0, 5.0, (20, length)))
    got = np.array([kernels.pairwise_sum(row, 0, length) for row in rows])
    np.testing.assert_array_equal(got, rows.sum(axis=1))


def test_peekpass_kernels_numpy_selects_the_reference_for_new_crowds() -> None:
    script = "from planner.fast import base as k; print(k.BACKEND, k.resolve(None), k.resolve('numba'))"
    env = {**os.environ, "PEEKPASS_KERNELS": "numpy"}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.split() == ["numpy", "numpy", "numba"]


def test_unknown_kernels_are_named_in_the_error() -> None:
    with pytest.raises(ValueError, match="numba, numpy"):
        kernels.resolve("fortran")


# Neighbour grid ----------------------------------------------------------


def _long_crowd(humans: int, kernels: str = "numba") -> tuple[Crowd, np.ndarray]:
    """``humans`` humans, one per metre of a 3 m wide hallway ``humans`` metres long."""
    scenario = dataclasses.replace(make_scenario("hallway-50", seed=1, humans=humans - 1), length_m=float(humans))
    backend = SimBackend(scenario)
    return _twin(backend.crowd, kernels), backend.robot.position_W.copy()


def test_the_grid_lists_exactly_the_pairs_within_the_cutoff() -> None:
    crowd, _ = _long_crowd(120)
    pos, act = crowd.positions_W, crowd.active
    grid = crowd_grid.NeighbourGrid(pos, act, crowd.radii_m)
    d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
    np.fill_diagonal(d, np.inf)
    within = (d < crowd_grid.CUTOFF_M) & act[:, None] & act[None, :]
    for i in range(crowd.size):
        np.testing.assert_array_equal(grid.neighbours[grid.start[i] : grid.start[i + 1]], np.flatnonzero(within[i]))


def test_the_grid_overtaking_rule_equals_sim_steering() -> None:
    crowd, robot = _long_crowd(150)
    _drive(crowd, robot, 40)  # people have met, some overtake
    crowd.desired_speeds_mps[::7] = 0.0  # standing people to be overtaken
    p = crowd.params
    robot_xy, robot_v = robot + np.array([2.0, 0.0]), np.array([0.3, 0.0])
    gain, reach = crowd._pair_constants(0.3)
    pairs = forces.pair_geometry(crowd.positions_W, crowd.velocities_W, robot_xy, robot_v, gain, reach)
    args = (crowd.directions, crowd.desired_speeds_mps, crowd.active, crowd.radii_m, crowd.hallway.half_width_m)
    ref_target, ref_by_robot = steering.overtake_targets(crowd.lane_y_m, pairs, *args, p.overtake_lookahead_m, p.overtake_margin_mps)
    grid = crowd_grid.NeighbourGrid(crowd.positions_W, crowd.active, crowd.radii_m)
    target, by_robot = grid.overtake_targets(
        crowd.lane_y_m, crowd.positions_W, crowd.velocities_W, crowd.active, crowd.radii_m, crowd.directions,
        crowd.desired_speeds_mps, robot_xy, robot_v, 0.3, crowd.hallway.half_width_m, p.overtake_lookahead_m,
        p.overtake_margin_mps, steering.ONCOMING_MPS,
    )
    assert (target != crowd.lane_y_m).sum() > 5  # the rule is exercised
    np.testing.assert_array_equal(target, ref_target)
    np.testing.assert_array_equal(by_robot, ref_by_robot)


def test_the_grid_agents_term_is_within_the_truncation_bound_of_all_pairs() -> None:
    crowd, robot = _long_crowd(300)
    p = crowd.params
    heading = np.tile([1.0, 0.0], (crowd.size, 1))
    gain, reach = crowd._pair_constants(0.3)
    pairs = forces.pair_geometry(crowd.positions_W, crowd.velocities_W, robot, None, gain, reach)
    weights = forces.fov_weights(pairs, heading, p.fov_lambda)
    dense = forces.agents_accel(*forces.agent_pair_accels(pairs, weights, p.agent_range_m))
    grid = crowd_grid.NeighbourGrid(crowd.positions_W, crowd.active, crowd.radii_m)
    sparse, _ = grid.agents(crowd.positions_W, crowd.active, crowd.radii_m, heading, robot, 0.3, p.agent_strength_mps2, p.agent_range_m, p.fov_lambda)
    bound = crowd_grid.truncation_bound_mps2(p.agent_strength_mps2, p.agent_range_m, 2.0 * float(crowd.radii_m.max()))
    assert bound < 1e-6
    dropped = (np.hypot(pairs.dx_m[:, :-1], pairs.dy_m[:, :-1]) >= crowd_grid.CUTOFF_M).sum(axis=1)
    err = np.abs(sparse - dense).max(axis=1)
    assert np.all(err <= bound * dropped + 1e-12)


def test_a_large_crowd_on_the_grid_follows_the_reference_within_a_micrometre_scale() -> None:
    grid_crowd, robot = _long_crowd(300)
    ref, _ = _long_crowd(300, kernels="numpy")
    assert grid_crowd._grid_applies(0.05, 0.3) and not ref._grid_applies(0.05, 0.3)
    _drive(grid_crowd, robot, 200)  # 10 s
    _drive(ref, robot, 200)
    # The same people walking (no exit or re-entry differs), positions within 1e-4 m.
    np.testing.assert_array_equal(grid_crowd.ids, ref.ids)
    np.testing.assert_array_equal(grid_crowd.active, ref.active)
    act = ref.active
    assert np.abs(grid_crowd.positions_W[act] - ref.positions_W[act]).max() < 1e-4


def test_small_crowds_and_long_steps_keep_the_dense_step() -> None:
    small, _ = _long_crowd(50)
    assert not small._grid_applies(0.05, 0.3)
    large, _ = _long_crowd(crowd_grid.GRID_MIN_HUMANS)
    assert large._grid_applies(0.1, 0.3)
    assert not large._grid_applies(2.0, 0.3)  # pairs to project could lie past the cutoff
    assert not _long_crowd(crowd_grid.GRID_MIN_HUMANS, kernels="numpy")[0]._grid_applies(0.1, 0.3)
