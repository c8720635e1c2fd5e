"""``peekpass eval-distilled``: one tiny cell end to end (agreement counts every tick, paired rows)."""

from __future__ import annotations

import pytest

from training import distilled_eval


@pytest.mark.parametrize("defer", [True, False])
def test_one_cell_pairs_peek_and_distilled_and_counts_every_tick(monkeypatch: pytest.MonkeyPatch, defer: bool) -> None:
    monkeypatch.setattr(distilled_eval, "CELLS", (("occlusion", "occluded-oncoming", (0.5,)),))
    monkeypatch.setattr(distilled_eval, "MAX_TIME_S", 1.0)
    report = distilled_eval.evaluate(1, progress=False, defer=defer)
    assert report["episodes_per_arm"] == 1 and report["defer_labels"] is defer
    (row,) = report["rows"]
    assert (row["scenario"], row["speed"], row["seed"]) == ("occluded-oncoming", 0.5, 1000)
    agreement = report["agreement"]
    assert agreement["ticks"] == 10  # 1 s at 10 Hz, every tick shadowed by peek
    assert sum(agreement["peek_label_ticks"].values()) == 10
    assert 0.0 <= agreement["label_agreement"] <= 1.0 and 0.0 <= agreement["fallback_rate"] <= 1.0
    assert set(report["safety"]) == set(distilled_eval.MARGINS)


def test_tuning_seeds_a_chosen_deferral_set_and_the_confusion_add_up(monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.state import Maneuver

    monkeypatch.setattr(distilled_eval, "CELLS", (("occlusion", "occluded-oncoming", (0.5,)),))
    monkeypatch.setattr(distilled_eval, "MAX_TIME_S", 1.0)
    report = distilled_eval.evaluate(1, progress=False, first_seed=7, defer_labels=frozenset({Maneuver.PASS}))
    (row,) = report["rows"]
    assert row["seed"] == 7 and report["first_seed"] == 7 and report["deferred"] == ["PASS"]
    agreement = report["agreement"]
    assert sum(sum(v.values()) for v in agreement["confusion"].values()) == agreement["ticks"] == 10
    assert {k: sum(v.values()) for k, v in agreement["confusion"].items()} == agreement["peek_label_ticks"]
    (scene,) = agreement["per_scenario"].values()
    assert scene["ticks"] == 10 and list(agreement["per_scenario"]) == ["occluded-oncoming@0.5"]


def test_cli_refuses_an_unknown_deferral_label(capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    assert main(["eval-distilled", "--seeds", "1", "--defer", "PEEK,JUMP"]) != 0
    assert "--defer" in capsys.readouterr().err
