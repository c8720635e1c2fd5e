"""The perception figure and ``sweep --perception``: configs, keys, the rule, the CLI end to end."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from app.cli import main
from experiments.sweeps.cli import sweep
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.figures import FIGURES, SweepOptions
from experiments.sweeps.perception_figure import miss_rate, summary
from perception import FaultParams, parse_perception_spec, perception_spec

DEFAULT_SPEC = "tracker:miss=0.1,fp=0.05,noise=0.05,latency=0.1"


def test_truth_episodes_keep_the_keys_they_had_before_perception_existed() -> None:
    # Keys of the tree with the perception field: a truth episode leaves it out of its key (schema 5, stack shipped).
    assert EpisodeConfig("hallway-25", "follow", 0).key == "25320a070c689ffb"
    assert EpisodeConfig("occluded-oncoming", "peek", 1000, max_time_s=30.0, human_speed_mps=1.0).key == "1ae53ef38620d099"


def test_a_tracker_episode_has_its_own_key_label_and_round_trips() -> None:
    truth = EpisodeConfig("hallway-50", "peek", 1000)
    tracked = EpisodeConfig("hallway-50", "peek", 1000, perception=DEFAULT_SPEC)
    assert tracked.key != truth.key
    assert tracked.arm == f"peek+{DEFAULT_SPEC}" and truth.arm == "peek"
    assert EpisodeConfig.from_dict(tracked.to_dict()) == tracked
    assert "perception" not in truth.to_dict()


def test_the_spec_text_round_trips_the_faults() -> None:
    faults = FaultParams(miss_rate=0.3, false_positives_per_scan=0.05, position_noise_m=0.05, latency_s=0.1)
    assert perception_spec(FaultParams()) == DEFAULT_SPEC
    assert parse_perception_spec(perception_spec(faults)).faults == faults
    assert parse_perception_spec("tracker").faults == FaultParams()
    assert parse_perception_spec("truth").mode == "truth"


def test_the_quick_figure_runs_truth_and_two_missed_detection_rates_of_peek() -> None:
    configs = FIGURES["perception"].build(SweepOptions(quick=True))
    assert [(c.scenario, c.perception) for c in configs] == [
        (scene, spec)
        for scene in ("hallway-25", "occluded-oncoming")
        for spec in (None, DEFAULT_SPEC, "tracker:miss=0.4,fp=0.05,noise=0.05,latency=0.1")
    ]
    assert {c.planner for c in configs} == {"peek"} and {c.seed for c in configs} == {1000}
    full = FIGURES["perception"].build(SweepOptions())
    assert len(full) == 5 * 6 * 10
    assert sorted({miss_rate({"perception": c.perception}) for c in full if c.perception}) == [0.0, 0.1, 0.2, 0.3, 0.4]


def _row(scene: str, seed: int, spec: str | None, time_s: float, contacts: int) -> dict[str, object]:
    row: dict[str, object] = {"scenario": scene, "seed": seed, "success": True, "time_to_goal_s": time_s,
                              "collisions_human": contacts}
    if spec is not None:
        row["perception"] = spec
    return row


def test_the_rule_holds_with_no_contacts_and_a_time_within_ten_percent() -> None:
    rows = [_row("hallway-50", s, None, 20.0, 0) for s in range(3)]
    rows += [_row("hallway-50", s, DEFAULT_SPEC, 21.0, 0) for s in range(3)]
    text = summary(rows)
    assert "Verdict: **holds**" in text
    assert "every human contact is counted instead" in text


def test_the_rule_fails_on_a_contact_or_a_slow_tracker() -> None:
    truth = [_row("hallway-50", s, None, 20.0, 0) for s in range(3)]
    contact = truth + [_row("hallway-50", s, DEFAULT_SPEC, 20.0, int(s == 1)) for s in range(3)]
    slow = truth + [_row("hallway-50", s, DEFAULT_SPEC, 23.0, 0) for s in range(3)]
    assert "(1) collisions_human with the tracker at the defaults: 1 over 3" in summary(contact)
    assert "Verdict: **fails**" in summary(contact)
    assert "Verdict: **fails**" in summary(slow)


def test_the_rule_counts_at_fault_contacts_when_the_episodes_record_them() -> None:
    rows = [{**_row("crossing", 0, None, 20.0, 2), "at_fault_contacts": 0},
            {**_row("crossing", 0, DEFAULT_SPEC, 20.5, 1), "at_fault_contacts": 0}]
    text = summary(rows)
    assert "(1) at_fault_contacts with the tracker at the defaults: 0 over 1" in text
    assert "Verdict: **holds**" in text


def test_peekpass_sweep_figure_perception_quick_writes_its_outputs(tmp_path: Path) -> None:
    code = main(["sweep", "--figure", "perception", "--quick", "--scenarios", "overtake", "--max-time", "2",
                 "--out", str(tmp_path)])
    assert code == 0
    with (tmp_path / "perception.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r.get("perception") or None for r in rows] == [
        None, DEFAULT_SPEC, "tracker:miss=0.4,fp=0.05,noise=0.05,latency=0.1"]
    assert [r["perception_miss_rate"] for r in rows] == ["", "0.1", "0.4"]
    assert (tmp_path / "perception.png").read_bytes().startswith(b"\x89PNG")
    assert "Rule (fixed before the runs)" in (tmp_path / "perception.md").read_text()


def test_sweep_perception_puts_every_episode_of_a_figure_on_the_tracker(tmp_path: Path) -> None:
    opts = SweepOptions(quick=True, seeds=1, scenarios=("demo-follow",), max_time_s=1.0,
                        perception="tracker:miss=0.2,fp=0.05,noise=0.05,latency=0.1")
    out = sweep("demos", opts, tmp_path, progress=False)
    assert {o.config.perception for o in out.report.outcomes} == {opts.perception}
    assert {o.metrics["perception_miss_rate"] for o in out.report.outcomes} == {0.2}
    assert any("Perception: the lidar tracker" in note for note in out.notes)


def test_the_sweep_flags_become_one_spec_text() -> None:
    from app.cli import build_parser
    from experiments.sweeps.cli import _perception

    args = build_parser().parse_args(["sweep", "--figure", "demos", "--perception", "tracker", "--miss-rate", "0.3",
                                      "--latency", "0.2"])
    assert _perception(args) == "tracker:miss=0.3,fp=0.05,noise=0.05,latency=0.2"
    assert _perception(build_parser().parse_args(["sweep", "--figure", "demos"])) is None


def test_miss_rates_pick_the_perception_figures_tracker_arms_and_truth_still_runs() -> None:
    configs = FIGURES["perception"].build(SweepOptions(first_seed=1010, seeds=2, miss_rates=(0.1,)))
    assert [(c.scenario, c.perception, c.seed) for c in configs] == [
        (scene, spec, seed)
        for scene in ("hallway-50", "occluded-oncoming", "doorways", "crossing", "blind-corner")
        for spec in (None, DEFAULT_SPEC)
        for seed in (1010, 1011)
    ]
    # The same episodes (keys) as the full figure's truth and default arms: a full run reuses them.
    full = {c.key for c in FIGURES["perception"].build(SweepOptions(first_seed=1010, seeds=2))}
    assert {c.key for c in configs} <= full


def test_miss_rates_is_a_usage_error_outside_the_perception_figure_or_above_one(tmp_path: Path,
                                                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--figure", "demos", "--miss-rates", "0.1", "--out", str(tmp_path)]) == 2
    assert "--miss-rates applies to figure 'perception' only" in capsys.readouterr().err
    assert main(["sweep", "--figure", "perception", "--miss-rates", "0.1,1.5", "--out", str(tmp_path)]) == 2
    assert "--miss-rates must be in [0, 1]" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
