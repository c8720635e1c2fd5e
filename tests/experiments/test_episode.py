"""Headless episodes and ``peekpass run``: metrics, determinism, maneuver accounting, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from experiments.episode import run_episode
from planner.registry import UnknownPlannerError
from planner.state import Command, Maneuver, Observation, PlanResult
from sim.scenarios import SCENARIOS, ScenarioError

#: The console script installed beside this interpreter.
PEEKPASS = str(Path(sys.executable).with_name("peekpass"))

ISSUE_METRICS = (
    "success",
    "time_to_goal_s",
    "avg_speed",
    "path_length_m",
    "collisions_human",
    "collisions_wall",
    "personal_space_violations",
    "human_path_changes",
    "min_distance_m",
    "time_in_personal_space_s",
    "jerk",
    "path_irregularity",
    "peeks",
    "failed_peeks",
    "rear_dodges",
)


def test_same_seed_same_metrics() -> None:
    a = run_episode("hallway-25", "follow", seed=5, max_time_s=12.0)
    b = run_episode("hallway-25", "follow", seed=5, max_time_s=12.0)
    c = run_episode("hallway-25", "follow", seed=6, max_time_s=12.0)
    assert a.deterministic_metrics == b.deterministic_metrics
    assert (a.trajectory == b.trajectory).all()
    assert a.deterministic_metrics != c.deterministic_metrics


def test_two_seeds_of_a_scene_without_a_random_crowd_are_two_episodes() -> None:
    # overtake places one walker and draws no crowd: the seed reaches the episode through the
    # planner's samples (issue 28: seeds 0 and 1 gave the very same episode)
    a = run_episode("overtake", "peek", seed=0)
    b = run_episode("overtake", "peek", seed=1)
    again = run_episode("overtake", "peek", seed=1)
    assert (b.trajectory == again.trajectory).all()
    assert a.trajectory.shape != b.trajectory.shape or (a.trajectory != b.trajectory).any()
    assert a.deterministic_metrics != b.deterministic_metrics
    assert a.metrics["seed"] == 0 and b.metrics["seed"] == 1


def test_peekpass_run_seed_0_and_1_differ(capsys: pytest.CaptureFixture[str]) -> None:
    out = []
    for seed in ("0", "1"):
        assert main(["run", "--scenario", "overtake", "--planner", "peek", "--seed", seed, "--json"]) == 0
        out.append(json.loads(capsys.readouterr().out))
    drop = ("seed", "planner_ms_mean", "planner_ms_max")
    assert {k: v for k, v in out[0].items() if k not in drop} != {k: v for k, v in out[1].items() if k not in drop}


def test_an_explicit_planner_seed_wins_over_the_episode_seed() -> None:
    from planner.registry import SEEDED_PLANNERS, make_episode_planner

    assert make_episode_planner("peek", 7).params.seed == 7  # type: ignore[attr-defined]
    assert make_episode_planner("peek", 7, seed=3).params.seed == 3  # type: ignore[attr-defined]
    assert "follow" not in SEEDED_PLANNERS and make_episode_planner("follow", 7).name == "follow"


def test_metrics_are_flat_json_with_every_measure() -> None:
    result = run_episode("overtake", "follow", seed=0, human_speed=1.0, max_time_s=8.0)
    m = json.loads(json.dumps(result.metrics))
    for key in ISSUE_METRICS + ("scenario", "planner", "seed", "human_speed"):
        assert key in m, key
    for label in Maneuver:
        assert f"time_in_{label.value.lower()}_s" in m
    assert m["scenario"] == "overtake" and m["planner"] == "follow" and m["human_speed"] == 1.0
    assert m["outcome"] == "timeout" and m["success"] is False and m["time_to_goal_s"] is None
    assert m["elapsed_s"] == pytest.approx(8.0)
    assert sum(m[f"time_in_{label.value.lower()}_s"] for label in Maneuver) == pytest.approx(8.0)


class _Scripted:
    """CRUISE, PEEK x2, CRUISE, PEEK (flagged failed), then FOLLOW: two peeks, one failed."""

    name = "scripted"

    def __init__(self) -> None:
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def plan(self, obs: Observation) -> PlanResult:
        labels = [Maneuver.CRUISE, Maneuver.PEEK, Maneuver.PEEK, Maneuver.CRUISE, Maneuver.PEEK]
        label = labels[self.k] if self.k < len(labels) else Maneuver.FOLLOW
        extras = {"failed_peek": 1.0} if self.k == 4 else {}
        self.k += 1
        return PlanResult(command=Command(0.2, 0.0), maneuver=label, extras=extras)


def test_maneuver_time_peeks_and_failed_peeks_follow_the_labels() -> None:
    m = run_episode("overtake", _Scripted(), max_time_s=1.0).metrics
    assert m["peeks"] == 2 and m["failed_peeks"] == 1
    assert m["time_in_peek_s"] == pytest.approx(0.3)
    assert m["time_in_cruise_s"] == pytest.approx(0.2)
    assert m["time_in_follow_s"] == pytest.approx(0.5)
    assert m["planner"] == "scripted"


def test_unknown_names_raise_clear_errors() -> None:
    with pytest.raises(ScenarioError, match="hallway-25"):
        run_episode("nowhere", "follow")
    with pytest.raises(UnknownPlannerError, match="follow"):
        run_episode("overtake", "teleport")


def test_cli_prints_one_json_object(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--scenario", "overtake", "--planner", "follow", "--max-time", "3", "--json"])
    out = capsys.readouterr().out
    assert code == 0
    m = json.loads(out)
    assert m["scenario"] == "overtake" and m["elapsed_s"] == pytest.approx(3.0)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--scenario", "nowhere", "--planner", "follow"], list(SCENARIOS)),
        (["--scenario", "overtake", "--planner", "teleport"], ["follow"]),
        (["--scenario", "overtake", "--planner", "follow", "--human-speed", "-1"], ["--human-speed"]),
        (["--scenario", "overtake", "--planner", "follow", "--width", "0.4"], ["--width", "robot"]),
        (["--scenario", "laned", "--planner", "follow", "--density", "0"], ["--density"]),
        (["--scenario", "overtake", "--planner", "follow", "--max-time", "-2"], ["--max-time"]),
    ],
)
def test_cli_bad_input_exits_2_naming_the_problem(argv: list[str], words: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *argv, "--json"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for word in words:
        assert word in err


def test_console_script_run_without_a_traceback() -> None:
    if not Path(PEEKPASS).exists():
        pytest.skip("peekpass console script not installed beside this interpreter")
    ok = subprocess.run(
        [PEEKPASS, "run", "--scenario", "demo-follow", "--planner", "follow", "--max-time", "2", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["scenario"] == "demo-follow"
    bad = subprocess.run(
        [PEEKPASS, "run", "--scenario", "hallway-7", "--planner", "follow"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr and "hallway-100" in bad.stderr


def test_cli_without_json_prints_a_readable_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "overtake", "--planner", "follow", "--max-time", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    table = dict(line.split(None, 1) for line in lines)
    assert table["scenario"] == "overtake" and table["outcome"] == "timeout"
    assert float(table["real_time_factor"]) > 0
