"""``peekpass replan``: the recorded observations re-planned open loop, diffed per tick."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import observation_from, read_recording, static_maps
from recording.replan import replan


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, EpisodeRecorder]:
    path = tmp_path_factory.mktemp("replan") / "peek.mcap"
    hook = EpisodeRecorder(path, keep=True)
    try:
        run_episode("hallway-25", "peek", seed=4, max_time_s=1.5, on_tick=hook)
    finally:
        hook.close()
    return path, hook


def test_recorded_observations_rebuild_the_planner_input(recorded) -> None:
    path, hook = recorded
    rec = read_recording(path)
    maps = static_maps(rec)
    for snap, data in zip(hook.snapshots, rec.json(topics.OBSERVATION.name), strict=True):
        obs = observation_from(data, maps)
        assert obs.robot == snap.obs.robot and obs.time_s == snap.obs.time_s
        assert np.array_equal(obs.visible, snap.obs.visible)
        assert np.array_equal(obs.static_occupied, snap.obs.static_occupied)
        assert [t.track_id for t in obs.tracks] == [t.track_id for t in snap.obs.tracks]
        for a, b in zip(obs.tracks, snap.obs.tracks, strict=True):
            assert np.array_equal(a.history_W, b.history_W) and np.array_equal(a.velocity_W, b.velocity_W)
        assert np.allclose(obs.laser_W, snap.obs.laser_W, rtol=0.0, atol=1e-6)  # 2^-20 m in the file


def test_the_same_planner_reproduces_every_tick(recorded, capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = recorded
    report = replan(path, "peek")
    assert report.ticks == 15 and report.diffs == []
    assert main(["replan", str(path), "--planner", "peek", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["differing_ticks"] == 0


def test_another_planner_differs_and_says_where(recorded, capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = recorded
    report = replan(path, "blind")
    assert report.ticks == 15 and report.diffs
    plans = {p["seq"]: p for p in read_recording(path).json(topics.PLAN.name)}
    for d in report.diffs:
        p = plans[d.seq]
        in_file = {"maneuver": p["maneuver"], "v_mps": p["command"]["v_mps"],
                   "omega_radps": p["command"]["omega_radps"], "total": p["chosen"]["total"],
                   **p["chosen"]["terms"]}
        for name in d.fields:
            assert d.recorded[name] == in_file.get(name) and d.recorded[name] != d.replanned[name]
    assert main(["replan", str(path), "--planner", "blind"]) == 1
    out = capsys.readouterr().out
    assert f"{len(report.diffs)} differ" in out and f"seq {report.diffs[0].seq:5d}" in out
    assert main(["replan", str(path), "--planner", "nosuch"]) == 2
