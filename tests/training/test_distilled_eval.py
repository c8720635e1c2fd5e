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
