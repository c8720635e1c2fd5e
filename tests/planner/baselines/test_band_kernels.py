"""HATEB's compiled band residuals are the numpy reference's, to the bit, and so are its plans."""

from __future__ import annotations

import numpy as np
import pytest

from planner.baselines.band_terms import TERMS, BandProblem, BandWeights
from planner.baselines.common import UnicycleLimits, WallField
from planner.baselines.hateb import HatebPlanner
from planner.fast import base as kernels
from planner.state import GridSpec, HumanTrack, RobotState
from sim.backend import SimBackend
from sim.scenarios import make_scenario

pytestmark = pytest.mark.skipif(kernels.numba is None, reason="numba is not importable")


def _problem(humans: int, seed: int) -> tuple[BandProblem, np.ndarray]:
    """A band of 10 poses down a 4 m hallway, ``humans`` walkers near it, and its warm start ``z``."""
    rng = np.random.default_rng(seed)
    grid = GridSpec(origin_x_m=-2.0, origin_y_m=-2.0, resolution_m=0.1, rows=40, cols=160)
    occupied = np.zeros((grid.rows, grid.cols), dtype=bool)
    occupied[:2], occupied[-2:] = True, True
    tracks = tuple(
        HumanTrack(track_id=i, position_W=xy, velocity_W=rng.normal(0.0, 1.0, 2), history_W=xy[None],
                   history_dt_s=0.1, radius_m=0.3)
        for i, xy in enumerate(np.column_stack([rng.uniform(0.5, 8.0, humans), rng.uniform(-1.2, 1.2, humans)]))
    )
    n = 10
    problem = BandProblem(
        robot=RobotState(x_m=0.0, y_m=0.1, theta_rad=0.05, v_mps=1.2, omega_radps=0.0),
        goal_W=np.array([7.0, 0.0]), humans=tracks, walls=WallField(grid, occupied),
        limits=UnicycleLimits(3.0, 2.0, 2.0, 0.1), robot_radius_m=0.35,
        pose_times_s=np.linspace(0.0, 4.0, n + 1), weights=BandWeights(),
    )
    xs = np.linspace(0.7, 7.0, n)
    z = np.concatenate([xs, np.zeros(n), np.zeros(n), np.full(n, 0.4)])
    return problem, z


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


@pytest.mark.parametrize("humans", [0, 1, 4])
def test_the_compiled_residuals_are_the_references_to_the_bit(humans: int) -> None:
    """Perturbed bands (sharp turns, backwards legs, bands through walkers and walls), every term."""
    rng = np.random.default_rng(humans)
    active: set[str] = set()
    for seed in range(6):
        problem, z = _problem(humans, seed)
        batch = z + rng.normal(0.0, 0.8, (41, z.size)) * (rng.random((41, z.size)) < 0.4)
        batch[:, 30:] = np.abs(batch[:, 30:]) + 0.03
        with kernels.backend("numpy"):
            ref = problem._stacked(batch)
        fast = problem._stacked(batch)
        assert fast.shape == ref.shape == (41, 7 * 10 + 3 * humans * 10 + 2)
        assert np.array_equal(_bits(fast), _bits(ref))
        blocks = problem._blocks(batch)
        active |= {name for name in TERMS if blocks[name].size and np.any(blocks[name] != 0.0)}
    # every term was exercised: a hinge active somewhere, not only zeros
    assert {"kinematics", "forward", "speed", "turn", "accel", "time", "walls", "goal"} <= active
    if humans:
        assert {"safety", "ttc", "direction"} <= active


def test_the_jacobian_and_residuals_of_one_band_match_the_reference() -> None:
    problem, z = _problem(3, 7)
    with kernels.backend("numpy"):
        ref_r, ref_j = problem.residuals(z), problem.jacobian(z)
    assert np.array_equal(_bits(problem.residuals(z)), _bits(ref_r))
    assert np.array_equal(_bits(problem.jacobian(z)), _bits(ref_j))


def test_hateb_plans_the_same_commands_on_either_path() -> None:
    """40 closed-loop ticks of the overtake scene, re-planned by a second planner on the reference."""
    backend = SimBackend(make_scenario("overtake", seed=3))
    fast, ref = HatebPlanner(), HatebPlanner()
    commands = 0
    with backend:
        for _ in range(40):
            obs = backend.observe()
            plan = fast.plan(obs)
            with kernels.backend("numpy"):
                plan_ref = ref.plan(obs)
            assert (plan.command.v_mps, plan.command.omega_radps) == (plan_ref.command.v_mps, plan_ref.command.omega_radps)
            assert plan.reason == plan_ref.reason
            commands += plan.command.v_mps != 0.0
            backend.send(plan.command)
            backend.advance(0.1)
    assert commands > 20  # it drove
