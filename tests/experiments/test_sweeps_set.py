"""``peekpass sweep --set NAME=VALUE``: planner parameters for the peek family, in the key and the files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from experiments.errors import UsageError
from experiments.sweeps import runner
from experiments.sweeps.cli import planner_overrides, sweep, with_planner_overrides
from experiments.sweeps.figures import FIGURES, SweepOptions
from planner.registry import make_episode_planner


def test_overrides_parse_sorted_and_each_bad_one_says_why() -> None:
    assert planner_overrides(["c_failsafe_speed=50", " c3 = 2.5"]) == (("c3", 2.5), ("c_failsafe_speed", 50.0))
    assert planner_overrides(None) == ()
    cases = {
        "c3": "NAME=VALUE",
        "=1": "NAME=VALUE",
        "nope=1": "'nope' is not a numeric planner parameter; valid: ",
        "predictor=1": "'predictor' is not a numeric planner parameter",
        "c3=fast": "'fast' is not a number",
        "c_failsafe_speed=-1": "greater than or equal to 0",
        "seed=3": "the episode's seed",
        "failsafe=0": "--raw",
        "hidden_speed_bound_mps=2": "--hidden-speed-bound",
    }
    for text, said in cases.items():
        with pytest.raises(UsageError) as err:
            planner_overrides([text])
        assert said in str(err.value), (text, str(err.value))
    with pytest.raises(UsageError, match="c3 given twice"):
        planner_overrides(["c3=1", "c3=2"])


def test_the_peek_family_takes_the_overrides_the_baselines_do_not_and_the_keys_change() -> None:
    plain = FIGURES["occlusion"].build(SweepOptions(quick=True))
    overridden = with_planner_overrides(plain, (("c_failsafe_speed", 50.0),), "occlusion")
    assert len(overridden) == len(plain)
    family = {"peek", "nopeek", "blind", "distilled"}
    for before, after in zip(plain, overridden, strict=True):
        if before.planner in family:
            assert after.params == {**before.params, "c_failsafe_speed": 50.0}
            assert after.key != before.key
        else:
            assert after == before, before.planner
    assert {c.planner for c in plain} - family  # the figure has baselines to leave alone


def test_a_name_the_figure_sets_in_its_cells_is_refused() -> None:
    laned = FIGURES["laned"].build(SweepOptions(quick=True, c1=1.0, c3=1.0))
    assert any("c3" in c.params for c in laned)
    with pytest.raises(UsageError, match="--set c3: figure 'laned' sets it"):
        with_planner_overrides(laned, (("c3", 2.0),), "laned")


def test_the_override_reaches_the_planner_and_names_the_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    built: list[tuple[str, dict[str, Any]]] = []

    def recording(name: str, seed: int, /, **overrides: Any) -> Any:
        built.append((name, dict(overrides)))
        return make_episode_planner(name, seed, **overrides)

    monkeypatch.setattr(runner, "make_episode_planner", recording)
    opts = SweepOptions(quick=True, scenarios=("crossing",), speeds=(1.0,), seeds=1, max_time_s=1.0,
                        planners=("peek", "cadrl"), planner_overrides=(("c_failsafe_speed", 50.0),))
    out = sweep("occlusion", opts, tmp_path, workers=1, progress=False)
    assert out.csv.name == "occlusion-c_failsafe_speed50.csv" and out.csv.exists()
    assert not out.report.failed
    assert sorted(name for name, _ in built) == ["cadrl", "peek"]
    assert all((kw.get("c_failsafe_speed") == 50.0) == (name == "peek") for name, kw in built)
    assert any("c_failsafe_speed=50" in note for note in out.notes)


def test_the_cli_takes_repeated_sets_and_a_bad_one_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep", "--figure", "demos", "--set", "c3=1", "--set", "nope=1", "--out", str(tmp_path)]) == 2
    assert "--set: 'nope' is not a numeric planner parameter" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before anything ran
