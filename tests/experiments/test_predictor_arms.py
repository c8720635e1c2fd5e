"""The human predictor as a choice of ``peekpass run`` and as arms of a sweep."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from app.cli import main
from experiments.errors import UsageError
from experiments.sweeps.cli import _with_predictor_arms, sweep
from experiments.sweeps.config import ConfigError, EpisodeConfig, predictor_arms
from experiments.sweeps.figures import SweepOptions
from experiments.sweeps.runner import run_one
from planner.registry import uses_predictor


def test_run_uses_the_chosen_predictor_and_reports_it(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--scenario", "hallway-25", "--planner", "peek", "--max-time", "1", "--json"]
    assert main([*argv, "--predictor", "resmix"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["predictor"] == "resmix" and metrics["ticks"] == 10
    assert main(argv) == 0
    assert "predictor" not in json.loads(capsys.readouterr().out)  # unchanged without the flag


def test_run_refuses_a_predictor_for_a_planner_without_one(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--scenario", "hallway-25", "--planner", "psmm", "--max-time", "1", "--predictor", "resmix"]
    assert main(argv) == 2
    assert "takes no predictor" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "--scenario", "hallway-25", "--planner", "peek", "--predictor", "oracle"])


def test_predictor_arms_repeat_only_the_predicting_planners() -> None:
    peek = EpisodeConfig.with_params("hallway-50", "peek", 1000, {"c3": 2.0}, human_speed_mps=1.5)
    psmm = EpisodeConfig("hallway-50", "psmm", 1000, human_speed_mps=1.5)
    arms = predictor_arms([peek, psmm], ("cv", "resmix"), "cv", uses_predictor)
    assert [(c.planner, c.predictor) for c in arms] == [("peek", None), ("peek", "resmix"), ("psmm", None)]
    # the default predictor's arm is the very episode a sweep without arms runs (same key as before arms existed)
    assert arms[0] == peek and arms[0].key == "b8ab90627b10a15d"  # RESULT_SCHEMA 5 (stack shipped), no predictor field
    assert arms[1].key != peek.key
    assert [c.row_fields()["planner"] for c in arms] == ["peek", "peek+resmix", "psmm"]
    assert arms[1].row_fields()["predictor"] == "resmix" and "predictor" not in arms[0].row_fields()
    assert EpisodeConfig.from_dict(json.loads(json.dumps(arms[1].to_dict()))) == arms[1]
    with pytest.raises(ConfigError):
        predictor_arms([peek], ("cv", "cv"), "cv", uses_predictor)
    with pytest.raises(UsageError, match="unknown predictor"):
        _with_predictor_arms([peek], ("cv", "oracle"))


def test_a_sweep_episode_runs_its_arm_s_predictor() -> None:
    config = EpisodeConfig("hallway-25", "peek", 0, max_time_s=0.5, predictor="resmix")
    out = run_one(config.to_dict())
    assert out["error"] == ""
    assert out["metrics"]["predictor_used"] == "resmix" and out["metrics"]["ticks"] == 5


def test_a_figure_sweep_runs_each_predictor_as_its_own_arm(tmp_path: Path) -> None:
    opts = SweepOptions(quick=True, seeds=1, speeds=(0.5,), scenarios=("hallway-25",), max_time_s=0.3,
                        predictors=("cv", "resmix"))
    out = sweep("speed", opts, tmp_path, progress=False)
    assert not out.report.failed
    with out.csv.open() as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(r["planner"] for r in rows) == sorted(
        ["peek", "peek+resmix", "nopeek", "nopeek+resmix", "blind", "blind+resmix", "distilled", "distilled+resmix"]
    )
    assert {r["predictor_used"] for r in rows if r["planner"].endswith("+resmix")} == {"resmix"}
    assert any("Predictor arms: cv, resmix" in note for note in out.notes)


def test_sweep_predictor_flag_is_the_one_arm_form(monkeypatch: pytest.MonkeyPatch) -> None:
    import experiments.sweeps.cli as sweeps_cli
    from app.cli import build_parser

    seen: list[SweepOptions] = []

    def fake_sweep(figure: str, opts: SweepOptions, out: Path, **kw: object) -> None:
        seen.append(opts)
        raise UsageError("stop here")

    monkeypatch.setattr(sweeps_cli, "sweep", fake_sweep)
    for argv, expected in ((["--predictor", "resmix"], ("resmix",)), (["--predictors", "cv,resmix"], ("cv", "resmix")), ([], None)):
        args = build_parser().parse_args(["sweep", "--figure", "speed", *argv])
        with pytest.raises(UsageError):
            sweeps_cli.cli_sweep(args)
        assert seen[-1].predictors == expected
    with pytest.raises(SystemExit):
        build_parser().parse_args(["sweep", "--figure", "speed", "--predictor", "cv", "--predictors", "cv,resmix"])
