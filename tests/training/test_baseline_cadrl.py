"""``peekpass train-baseline cadrl``: the recipe runs end to end, seeded, and its weights plan."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import build_parser
from experiments.errors import UsageError
from planner.baselines.cadrl import CadrlPlanner
from planner.baselines.cadrl_value import load_weights
from tests.scenes import GOAL, START, crossing_hallway
from training.baseline import TrainConfig, cli_train, train_cadrl

TINY = TrainConfig(
    seed=3, imitation_episodes=2, rl_episodes=2, imitation_epochs=2, steps_per_episode=3, episode_time_s=4.0
)


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("cadrl") / "tiny.pt"
    meta = train_cadrl(TINY, out, progress=False)
    return out, meta


def test_training_writes_loadable_weights_with_the_recipe(tiny_weights: tuple[Path, dict[str, Any]]) -> None:
    path, meta = tiny_weights
    value, stored = load_weights(path)
    assert stored["seed"] == 3 and stored["rl_episodes"] == 2
    assert stored["imitation_states"] == meta["imitation_states"]
    assert int(meta["imitation_states"]) > 0 and int(meta["replay_states"]) > int(meta["imitation_states"])
    assert "train-baseline cadrl" in str(stored["command"])
    assert np.all(np.isfinite(value(np.zeros((4, 14)))))


def test_trained_weights_drive_the_planner(tiny_weights: tuple[Path, dict[str, Any]]) -> None:
    path, _ = tiny_weights
    planner = CadrlPlanner(weights=str(path))
    result = planner.plan(crossing_hallway(True).observe(0.0, START, GOAL))
    assert result.command.is_finite() and result.chosen is not None


def test_training_is_seeded(tiny_weights: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    path, _ = tiny_weights
    train_cadrl(TINY, tmp_path / "again.pt", progress=False)
    first, _ = load_weights(path)
    second, _ = load_weights(tmp_path / "again.pt")
    probe = np.random.default_rng(0).normal(size=(16, 14))
    assert np.allclose(first(probe), second(probe))


def test_missing_weights_make_the_planner_stop_with_a_reason(tmp_path: Path) -> None:
    planner = CadrlPlanner(weights=str(tmp_path / "absent.pt"))
    result = planner.plan(crossing_hallway(True).observe(0.0, START, GOAL))
    assert result.command.v_mps == 0.0
    assert "weights" in result.reason


def test_cli_rejects_zero_episodes() -> None:
    args = build_parser().parse_args(["train-baseline", "cadrl", "--episodes", "0"])
    with pytest.raises(UsageError):
        cli_train(args)
