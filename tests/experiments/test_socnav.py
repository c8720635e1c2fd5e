"""``peekpass socnav``: episode selection, one tiny run end to end, its summary and files, bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from experiments.socnav import PROTOCOL, VISIBLE, Variant, _same_variant, select_episodes, summarise


def _scene(tmp_path: Path) -> Path:
    """Person 1: 6.6 m in 8.8 s (an episode); 2: 3 m only; 3: 8 m in 4 s only; 4: 7 m in 8.8 s (an episode).

    Person 5 walks across person 1's way later, 1.5 m aside of their line.
    """
    rows = [f"{k * 10} 1 {k * 0.3:.3f} 0.0" for k in range(23)]
    rows += [f"{k * 10} 2 {k * 0.15:.3f} 5.0" for k in range(21)]
    rows += [f"{k * 10} 3 {k * 0.8:.3f} -5.0" for k in range(11)]
    rows += [f"{k * 10} 4 {7.0 - k * 7.0 / 22:.3f} -3.0" for k in range(23)]
    rows += [f"{(k + 5) * 10} 5 4.0 {-3.0 + k * 0.3:.3f}" for k in range(12)]
    path = tmp_path / "tiny_scene.txt"
    path.write_text("\n".join(rows) + "\n")
    return path


def test_selection_is_far_and_long_enough_people_in_id_order_from_the_offset(tmp_path: Path) -> None:
    data = str(_scene(tmp_path))
    assert [e.ped_id for e in select_episodes([data])] == [1, 4]
    assert [(e.index, e.ped_id) for e in select_episodes([data], first=1)] == [(1, 4)]
    assert [e.ped_id for e in select_episodes([data], count=1)] == [1]
    assert [e.ped_id for e in select_episodes([data], min_length_m=2.0)] == [1, 2, 4]
    # Two files are one scene, listed file by file.
    assert [e.ped_id for e in select_episodes([data, data], first=1, count=2)] == [4, 1]


def test_summary_ratios_are_over_successes() -> None:
    base: dict[str, Any] = {"at_fault_contacts": 0, "at_rest_contacts": 1, "other_moving_contacts": 0,
            "personal_space_violations": 2, "min_distance_m": 0.4, "jerk": 1.0}
    rows: list[dict[str, Any]] = [
        {**base, "success": True, "outcome": "success", "time_to_goal_ratio": 0.8, "path_length_ratio": 1.0},
        {**base, "success": True, "outcome": "success", "time_to_goal_ratio": 1.4, "path_length_ratio": 1.2},
        {**base, "success": False, "outcome": "collision", "at_fault_contacts": 1, "min_distance_m": -0.1,
         "time_to_goal_ratio": None, "path_length_ratio": None},
    ]
    s = summarise(rows)
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["time_to_goal_ratio"] == pytest.approx(1.1) and s["time_to_goal_ratio_median"] == pytest.approx(1.1)
    assert s["path_length_ratio"] == pytest.approx(1.1)
    assert (s["at_fault_contacts"], s["at_rest_contacts"], s["personal_space_violations"]) == (1, 3, 6)
    assert s["episodes_with_at_fault_contact"] == 1
    assert s["outcomes"] == {"collision": 1, "success": 2}
    assert s["min_distance_m"] == pytest.approx(-0.1)


def test_a_tiny_socnav_run_prints_one_summary_and_writes_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _scene(tmp_path)
    out = tmp_path / "out"
    code = main(["socnav", "--data", str(data), "--episodes", "1", "--planners", "peek", "--json", "--out", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["protocol"] == PROTOCOL and "do not react to the robot" in captured.err
    assert result["stack"] == "shipped" and result["predictor"] == "cv" and result["episodes"] == 1
    peek = result["planners"]["peek"]
    for key in ("success_rate", "at_fault_contacts", "at_rest_contacts", "time_to_goal_ratio",
                "time_to_goal_ratio_median", "path_length_ratio", "personal_space_violations", "min_distance_m", "jerk"):
        assert key in peek
    assert peek["episodes"] == 1
    assert peek["success_rate"] == 1.0 and peek["at_fault_contacts"] == 0
    assert 0.2 < peek["time_to_goal_ratio"] < 3.0
    rows = [json.loads(line) for line in (out / "socnav-episodes.jsonl").read_text().splitlines()]
    assert [(r["ped_id"], r["planner"], r["stack"], r["predictor"]) for r in rows] == [(1, "peek", "shipped", "cv")]
    assert rows[0]["human_time_s"] == pytest.approx(8.8)
    assert rows[0]["path_xy"][0] == pytest.approx([0.0, 0.0])  # the recording's own frame
    assert (out / "socnav-paths.png").stat().st_size > 0
    assert (out / "socnav-episodes.csv").read_text().startswith("scene,episode,ped_id,planner")
    # Run again on the same folder: the finished episode is not run again.
    assert main(["socnav", "--data", str(data), "--episodes", "1", "--planners", "peek", "--json", "--out", str(out)]) == 0
    assert "(0 to run)" in capsys.readouterr().err
    assert len((out / "socnav-episodes.jsonl").read_text().splitlines()) == 1


def test_bad_input_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = str(_scene(tmp_path))
    assert main(["socnav", "--data", data, "--planners", "peek,nope"]) == 2
    assert "unknown planner nope" in capsys.readouterr().err
    assert main(["socnav", "--data", str(tmp_path / "missing.txt")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["socnav", "--data", data, "--first-episode", "5"]) == 2
    assert "no episode" in capsys.readouterr().err


def _one_episode_run(tmp_path: Path) -> tuple[list[str], Path]:
    """A resumable one-episode ``socnav --json`` command on the hand-written scene, and its output folder."""
    out = tmp_path / "out"
    data = str(_scene(tmp_path))
    return ["socnav", "--data", data, "--episodes", "1", "--planners", "peek", "--json", "--out", str(out)], out


def test_the_protocol_variant_is_recorded_and_a_resumed_run_keeps_to_its_own(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base, out = _one_episode_run(tmp_path)
    assert main(base) == 0
    visible = json.loads(capsys.readouterr().out)
    assert (visible["protocol_variant"], visible["outside_field"], visible["field_margin_m"]) == (
        "visible-plaza/1", "visible", None)
    assert main([*base, "--outside-field", "unseen", "--field-margin-m", "1.5"]) == 0
    captured = capsys.readouterr()
    unseen = json.loads(captured.out)
    assert "(1 to run); unseen-field/1" in captured.err  # the visible row is not reused
    assert (unseen["protocol_variant"], unseen["outside_field"], unseen["field_margin_m"]) == (
        "unseen-field/1", "unseen", 1.5)
    rows = [json.loads(line) for line in (out / "socnav-episodes.jsonl").read_text().splitlines()]
    assert [(r["protocol_variant"], r["field_margin_m"]) for r in rows] == [("visible-plaza/1", None),
                                                                           ("unseen-field/1", 1.5)]
    summary = json.loads((out / "socnav-summary.json").read_text())
    assert summary["protocol_variant"] == "unseen-field/1" and summary["planners"]["peek"]["episodes"] == 1
    # The same variant again: its row is reused; another margin is another variant's run.
    assert main([*base, "--outside-field", "unseen", "--field-margin-m", "1.5"]) == 0
    assert "(0 to run)" in capsys.readouterr().err
    assert main([*base, "--outside-field", "unseen", "--field-margin-m", "-1"]) == 2
    assert "--field-margin-m must be >= 0" in capsys.readouterr().err


def test_a_parameter_flag_given_where_its_variant_does_not_run_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = str(_scene(tmp_path))
    # The visible plaza has no field: a margin there is refused whatever its value, in range or not.
    for margin in ("1.5", "-1"):
        assert main(["socnav", "--data", data, "--field-margin-m", margin]) == 2
        assert "--field-margin-m is used with --outside-field unseen only" in capsys.readouterr().err
    # People who appear do not walk in: a cap without --entry walk-in is refused; with it, it must be > 0.
    assert main(["socnav", "--data", data, "--walk-in-s", "2"]) == 2
    assert "--walk-in-s is used with --entry walk-in only" in capsys.readouterr().err
    assert main(["socnav", "--data", data, "--entry", "walk-in", "--walk-in-s", "0"]) == 2
    assert "--walk-in-s must be > 0" in capsys.readouterr().err


def test_the_walk_in_variant_is_said_recorded_and_kept_by_a_resumed_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base, out = _one_episode_run(tmp_path)
    assert main(base) == 0
    appear = json.loads(capsys.readouterr().out)
    assert (appear["entry"], appear["walk_in_max_s"], appear["protocol"]) == ("appear", None, PROTOCOL)
    assert main([*base, "--entry", "walk-in", "--walk-in-s", "2"]) == 0
    captured = capsys.readouterr()
    walked = json.loads(captured.out)
    assert "(1 to run); visible-plaza/1+walk-in/1" in captured.err  # the appear row is not reused
    assert (walked["protocol_variant"], walked["entry"], walked["walk_in_max_s"]) == (
        "visible-plaza/1+walk-in/1", "walk-in", 2.0)
    # Said with the result: the walked-in part is the protocol's, not recorded motion.
    assert walked["protocol"].startswith(PROTOCOL) and "not recorded" in walked["protocol"]
    assert "not recorded" in captured.err
    rows = [json.loads(line) for line in (out / "socnav-episodes.jsonl").read_text().splitlines()]
    assert [(r["protocol_variant"], r["entry"], r["walk_in_max_s"]) for r in rows] == [
        ("visible-plaza/1", "appear", None), ("visible-plaza/1+walk-in/1", "walk-in", 2.0)]
    # Resumed: the same variant and cap reuse their row; another cap, or the unseen field, is another run.
    assert main([*base, "--entry", "walk-in", "--walk-in-s", "2"]) == 0
    assert "(0 to run)" in capsys.readouterr().err
    assert main([*base, "--entry", "walk-in", "--walk-in-s", "3"]) == 0
    assert "(1 to run)" in capsys.readouterr().err
    assert main([*base, "--entry", "walk-in", "--walk-in-s", "2", "--outside-field", "unseen",
                 "--field-margin-m", "1.5"]) == 0
    captured = capsys.readouterr()
    assert "(1 to run); unseen-field/1+walk-in/1" in captured.err
    summary = json.loads(captured.out)
    assert (summary["field_margin_m"], summary["walk_in_max_s"]) == (1.5, 2.0)
    assert main(base) == 0
    assert "(0 to run); visible-plaza/1" in capsys.readouterr().err


def test_rows_stored_before_the_variants_count_as_the_visible_plaza() -> None:
    legacy = {"scene": "s", "ped_id": 1, "planner": "peek"}
    assert _same_variant(legacy, VISIBLE)
    assert not _same_variant(legacy, Variant("unseen", 1.0))
    assert _same_variant({**legacy, **Variant("unseen", 1.0).record()}, Variant("unseen", 1.0))
    assert not _same_variant({**legacy, **Variant("unseen", 1.0).record()}, Variant("unseen", 2.0))
    # Rows stored before --entry appeared: people appeared, under either plaza.
    unseen_before = {**legacy, "protocol_variant": "unseen-field/1", "outside_field": "unseen", "field_margin_m": 1.5}
    assert _same_variant(unseen_before, Variant("unseen", 1.5))
    assert not _same_variant(unseen_before, Variant("unseen", 1.5, "walk-in", 4.0))
    assert not _same_variant(legacy, Variant(entry="walk-in"))
