"""``peekpass train-distilled``: a tiny DAgger run end to end, and its weights plan (a smoke run, seconds)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from app.cli import main
from planner.distilled.planner import DistilledPlanner
from planner.distilled.policy import DistilledPolicy
from planner.peek_pass import make_peek_planner
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation
from training.distilled import DaggerConfig, Dataset, rollout_episode, train_distilled

TINY = DaggerConfig(
    iterations=2, episodes_per_iteration=1, episode_time_s=1.0, epochs=1, scenarios=("overtake", "occluded-oncoming")
)


def test_two_iterations_write_weights_a_record_and_a_plot(tmp_path: Path) -> None:
    out = tmp_path / "d.npz"
    meta = train_distilled(TINY, out, plot=tmp_path / "d.png", progress=False)
    assert [r["iteration"] for r in meta["iterations"]] == [0, 1]
    assert [r["beta"] for r in meta["iterations"]] == [1.0, TINY.beta0]
    first, second = meta["iterations"]
    assert first["on_policy_action_accuracy"] is None and 0.0 <= second["on_policy_action_accuracy"] <= 1.0
    # 1 s at 10 Hz per episode, every tick labelled, aggregated across iterations.
    assert first["new_states"] == second["new_states"] == 10 and second["states"] == 20
    stored = json.loads(out.with_suffix(".json").read_text())
    assert stored["iterations"] == meta["iterations"] and set(stored["caps"]) == {"p_static", "p_human", "p_contact", "rho"}
    assert (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"
    planner = DistilledPlanner(DistilledPolicy.load(out))
    obs = hallway_observation(RobotState(5.0, -0.75, 0.0, 1.0), (Walker(8.0, -0.75, 0.5),), goal_x_m=20.0)
    result = planner.plan(obs)
    assert result.chosen is not None and np.isfinite(result.command.v_mps)


def test_every_visited_state_gets_peeks_label() -> None:
    data = Dataset()
    ticks, agree = rollout_episode(
        "occluded-oncoming", 3, 1.0, make_peek_planner(), None, 1.0, np.random.default_rng(0), 0.5, data
    )
    assert (ticks, agree) == (5, 0) and len(data) == 5 and len(data.risk) == 5


def test_cli_runs_one_iteration(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "cli.npz"
    code = main(
        ["train-distilled", "--iterations", "1", "--episodes", "1", "--epochs", "1", "--episode-time", "0.5",
         "--seed", "3", "--out", str(out), "--quiet"]
    )
    assert code == 0 and out.exists()
    assert "wrote" in capsys.readouterr().out


def test_calibrate_caps_rewrites_only_the_caps(tmp_path: Path) -> None:
    from training.distilled import calibrate_caps

    out = tmp_path / "c.npz"
    train_distilled(dataclasses.replace(TINY, iterations=1), out, progress=False)
    before = DistilledPolicy.load(out)
    caps = calibrate_caps(out, episodes=1, seed=5, quantile=1.0, episode_time_s=1.0, progress=False)
    after = DistilledPolicy.load(out)
    assert after.caps == caps and caps.p_static >= 0.0
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(before.layers, after.layers, strict=True))
    assert json.loads(out.with_suffix(".json").read_text())["caps_calibration"]["states"] == 10


def test_each_state_carries_the_class_executed_and_the_label_of_the_tick_before() -> None:
    from planner.config import PlannerParams
    from planner.distilled.policy import LABELS, feature_slice

    data = Dataset()
    rollout_episode("overtake", 1, None, make_peek_planner(), None, 1.0, np.random.default_rng(0), 0.5, data)
    params = PlannerParams()
    turns = params.first_turn_levels
    assert not np.stack(data.x)[0, feature_slice("last_class")].any()  # the first tick remembers nothing
    for k in range(1, len(data)):
        speed_level, turn_level = divmod(data.action[k - 1], turns)  # the expert drove: its class was executed
        expected = [speed_level / (params.first_speed_levels - 1), 2.0 * turn_level / (turns - 1) - 1.0, 1.0]
        assert np.allclose(data.x[k][feature_slice("last_class")], expected)
        assert data.x[k][feature_slice("last_label")].tolist() == [float(i == data.label[k - 1]) for i in range(len(LABELS))]
    assert data.scenario == ["overtake"] * len(data)
