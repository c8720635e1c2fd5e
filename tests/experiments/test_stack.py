"""The shipped stack is what is measured: headless episodes run planner + governor unless ``raw``."""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import pytest

import experiments.episode
from app.cli import main
from app.runtime.loop import Runtime
from app.settings import Settings
from experiments.episode import run_episode
from experiments.sweeps import summary
from experiments.sweeps.cli import sweep
from experiments.sweeps.config import STACKS, EpisodeConfig
from experiments.sweeps.figures import SweepOptions
from experiments.sweeps.runner import run_sweep
from planner.peek_pass import PeekPassPlanner
from planner.registry import make_episode_planner
from planner.state import Command, Maneuver, Observation, PlanResult
from safety import SafetyGovernor, SafetyLimits
from tests.app.fakes import GoalPlanner, HallwayBackend


class _NoGovernor(SafetyGovernor):
    def govern(self, *args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the raw stack ran the governor")


def test_peekpass_run_json_says_which_stack_ran_and_raw_runs_without_the_governor(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    argv = ["run", "--scenario", "overtake", "--planner", "peek", "--max-time", "2", "--json"]
    assert main(argv) == 0
    shipped = json.loads(capsys.readouterr().out)
    assert shipped["stack"] == "shipped" and shipped["governor_clips"] == 0
    monkeypatch.setattr(experiments.episode, "SafetyGovernor", _NoGovernor)
    assert main([*argv, "--raw"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["stack"] == "raw" and raw["governor_clips"] is None
    with pytest.raises(AssertionError, match="raw stack ran the governor"):
        main(argv)


def test_the_table_of_peekpass_run_names_the_stack(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "overtake", "--planner", "follow", "--max-time", "1", "--raw"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "stack: raw"


class _Flat:
    """Asks 3 m/s straight on, whatever it sees (a planner with no test of its own)."""

    name = "flat"

    def reset(self) -> None:
        pass

    def plan(self, obs: Observation) -> PlanResult:
        return PlanResult(command=Command(3.0, 0.0), maneuver=Maneuver.CRUISE)


def test_the_governor_holds_a_planner_without_a_fail_safe_to_the_law_and_raw_does_not() -> None:
    """Baselines get the governor's version of the law: its clips are counted, none of them of an
    admitted plan (this planner admits nothing), and the robot goes slower than it asks."""
    shipped = run_episode("doorways", _Flat(), seed=1000, max_time_s=6.0)
    raw = run_episode("doorways", _Flat(), seed=1000, max_time_s=6.0, raw=True)
    assert shipped.metrics["governor_clips"] > 0 and shipped.metrics["governor_admitted_clips"] == 0
    assert shipped.trajectory[:, 3].max() < raw.trajectory[:, 3].max()


def test_shipped_and_raw_differ_on_a_hidden_walker_scene_in_the_expected_direction() -> None:
    """At the cross corridor the shipped stack slows for the corridor nobody can see into: no late
    detection of a hidden walker, and slower to the goal than the planner alone, which sees one late."""
    shipped = run_episode("crossing", "blind", seed=1000, max_time_s=20.0)
    raw = run_episode("crossing", "blind", seed=1000, max_time_s=20.0, raw=True)
    assert (shipped.metrics["stack"], raw.metrics["stack"]) == ("shipped", "raw")
    assert shipped.metrics["success"] and raw.metrics["success"]
    assert shipped.metrics["late_detections"] == 0 < raw.metrics["late_detections"]
    assert shipped.metrics["time_to_goal_s"] > raw.metrics["time_to_goal_s"]
    assert shipped.metrics["governor_admitted_clips"] == 0


def test_the_sweep_key_and_row_carry_the_stack() -> None:
    shipped = EpisodeConfig("crossing", "blind", 1000)
    raw = replace(shipped, stack="raw")
    assert shipped.stack == "shipped" and shipped.key != raw.key
    assert shipped.row_fields()["stack"] == "shipped" and raw.row_fields()["stack"] == "raw"
    assert EpisodeConfig.from_dict(raw.to_dict()) == raw


def test_headless_episodes_use_the_limits_serve_builds_from_the_default_settings() -> None:
    runtime = Runtime(Settings(viser=False, record=False), backend=HallwayBackend(), planner=GoalPlanner())
    assert runtime.governor.limits == SafetyLimits()


def test_sweep_rows_and_summaries_name_the_stack_each_episode_ran(tmp_path: Path) -> None:
    configs = [EpisodeConfig("overtake", "follow", 0, max_time_s=1.0, stack=stack) for stack in STACKS]
    report = run_sweep(configs, tmp_path, progress=False)
    rows = sorted((o.row() for o in report.outcomes), key=lambda r: str(r["stack"]))
    assert [(r["stack"], r["governor_clips"]) for r in rows] == [("raw", None), ("shipped", 0)]
    line = summary.stack_line(rows)
    assert line.startswith("Stack: **raw**") and "**shipped**" in line


def test_every_governor_limit_is_the_setting_of_its_name() -> None:
    changed: dict[str, Any] = {f.name: (not f.default if isinstance(f.default, bool) else 0.5 * float(f.default))  # type: ignore[arg-type]
                               for f in fields(SafetyLimits)}
    runtime = Runtime(Settings(viser=False, record=False, **changed), backend=HallwayBackend(), planner=GoalPlanner())
    assert runtime.governor.limits == SafetyLimits(**changed)


def test_a_hidden_speed_bound_reaches_planner_and_governor_and_a_lower_one_lets_the_robot_go_faster(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A sweep of the bound changes both halves of the law alike, as a robot deployed with
    ``PEEKPASS_HIDDEN_SPEED_BOUND_MPS`` at that value whose planner assumes the same."""
    built: list[SafetyLimits] = []

    class _Recording(SafetyGovernor):
        def __init__(self, limits: SafetyLimits) -> None:
            built.append(limits)
            super().__init__(limits)

    monkeypatch.setattr(experiments.episode, "SafetyGovernor", _Recording)
    planner = make_episode_planner("peek", 1000)
    assert isinstance(planner, PeekPassPlanner)
    low = run_episode("doorways", planner, seed=1000, max_time_s=6.0, hidden_speed_bound=1.0)
    assert planner.params.hidden_speed_bound_mps == 1.0 and built[-1].hidden_speed_bound_mps == 1.0
    high = run_episode("doorways", "peek", seed=1000, max_time_s=6.0, hidden_speed_bound=2.5)
    assert built[-1].hidden_speed_bound_mps == 2.5
    assert (low.metrics["hidden_speed_bound_mps"], high.metrics["hidden_speed_bound_mps"]) == (1.0, 2.5)
    assert "hidden_speed_bound_mps" not in run_episode("overtake", "follow", seed=0, max_time_s=0.5).metrics
    # Fewer hidden-people scenarios to stop for: farther down the hallway of doors in the same 6 s.
    assert low.trajectory[-1, 0] > high.trajectory[-1, 0]


def test_a_sweep_of_the_bound_keys_and_names_its_episodes_by_it(tmp_path: Path) -> None:
    plain = EpisodeConfig("crossing", "peek", 1000)
    bound = EpisodeConfig("crossing", "peek", 1000, hidden_speed_bound_mps=2.0)
    assert "hidden_speed_bound_mps" not in plain.to_dict() and bound.to_dict()["hidden_speed_bound_mps"] == 2.0
    assert plain.key != bound.key and EpisodeConfig.from_dict(bound.to_dict()) == bound
    opts = SweepOptions(quick=True, scenarios=("crossing",), speeds=(1.0,), seeds=1, max_time_s=1.0,
                        planners=("peek",), hidden_speed_bound_mps=2.0)
    out = sweep("occlusion", opts, tmp_path, progress=False)
    assert out.csv.name == "occlusion-bound2.csv" and not out.report.failed
    assert [o.metrics["hidden_speed_bound_mps"] for o in out.report.outcomes] == [2.0]
    assert any("Hidden-speed bound" in n for n in out.notes)
    with pytest.raises(ValueError, match="hidden_speed_bound"):
        run_episode("crossing", "peek", seed=0, max_time_s=0.5, hidden_speed_bound=0.0)
