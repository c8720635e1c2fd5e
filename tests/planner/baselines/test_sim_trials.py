"""The baselines in the simulator's hallway-25 trials (reacting social-force crowd).

"Empty" is the trial without the random crowd (density 0: only the walker
the robot starts behind, at 1.0 m/s); "walkers" adds the default crowd of two
humans per 10 m walking both ways at 1.0 m/s.
"""

from __future__ import annotations

import pytest

from experiments.episode import run_episode

TRIALS = [
    pytest.param(0.0, 0, id="empty-seed0"),
    pytest.param(0.0, 1, id="empty-seed1", marks=pytest.mark.slow),
    pytest.param(None, 0, id="walkers-seed0"),
    pytest.param(None, 1, id="walkers-seed1", marks=pytest.mark.slow),
    pytest.param(None, 2, id="walkers-seed2", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name", ["cadrl", "psmm", "hateb"])
@pytest.mark.parametrize(("density", "seed"), TRIALS)
def test_reaches_the_goal_without_collisions(name: str, density: float | None, seed: int) -> None:
    result = run_episode("hallway-25", name, seed=seed, human_speed=1.0, density=density)
    m = result.metrics
    assert m["collisions_human"] == 0
    assert m["collisions_wall"] == 0
    assert m["success"], m["outcome"]
    assert m["planner"] == name


@pytest.mark.parametrize("name", ["cadrl", "psmm", "hateb"])
def test_hardware_profile_meets_an_oncoming_walker_without_collisions(name: str) -> None:
    """The 1 m/s robot behind a walker, with another coming down the passing lane."""
    m = run_episode("demo-oncoming", name, seed=0).metrics
    assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
    assert m["success"], m["outcome"]
