"""``peekpass bench tracker``: MOTA, IDF1 and ID switches per 100 m against the lidar's ground truth."""

from __future__ import annotations

import json

import motmetrics as mm
import numpy as np
import pytest

from app.cli import main
from bench.tracker import _summary, goal_met


def test_bench_tracker_quick_json_reports_both_arms_per_scene(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "tracker", "--quick", "--json", "--max-time", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["benchmark"] == "tracker" and report["match_m"] == 0.5
    assert report["goal"] == {"mota": 0.85, "switches_per_100m": 1.0}
    assert list(report["arms"]) == ["clean", "faults"]
    for arm in report["arms"].values():
        assert list(arm["scenes"]) == ["hallway-50", "overtake"]
        for scene in arm["scenes"].values():
            assert scene["goal_met"] == goal_met(scene)
        overall = arm["overall"]
        assert {"mota", "idf1", "id_switches", "switches_per_100m", "travel_m", "goal_met"} <= set(overall)
        assert overall["frames"] == 40  # two 2 s episodes at 10 Hz
        assert overall["objects"] > 0 and overall["travel_m"] > 0


def test_the_summary_counts_an_id_switch_and_the_switches_per_100_m() -> None:
    acc = mm.MOTAccumulator(auto_id=True)
    truth = np.array([[1.0, 0.0]])
    for hyp in (1, 1, 2, 2):
        acc.update([7], [hyp], np.sqrt(mm.distances.norm2squared_matrix(truth, truth + 0.1, max_d2=0.25)))
    acc.update([7], [], np.zeros((1, 0)))
    out = _summary([acc], travel_m=50.0)
    assert (out["id_switches"], out["switches_per_100m"], out["misses"], out["frames"]) == (1, 2.0, 1, 5)
    assert out["mota"] == pytest.approx(1 - 2 / 5)



def test_the_goal_is_judged_on_mota_and_the_switches_per_100_m() -> None:
    base = {"mota": 0.9, "switches_per_100m": 1.0}
    assert goal_met(base)
    assert not goal_met({**base, "mota": 0.849})
    assert not goal_met({**base, "switches_per_100m": 1.01})
    assert not goal_met({**base, "switches_per_100m": None})  # no travel: not judged met
