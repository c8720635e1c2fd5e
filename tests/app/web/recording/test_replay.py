"""``peekpass replay``: the replay API over a recording (events, ticks, truncation)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.web.replay import FILE_ID, ReplayIndex, create_replay_app
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import read_recording


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    hook = EpisodeRecorder(path)
    hook.recorder.flush_period_s = 0.0  # many small chunks, so a cut file keeps some whole ones
    try:
        run_episode("hallway-25", "peek", seed=5, max_time_s=3.0, on_tick=hook)
    finally:
        hook.close()
    return path


def test_the_replay_serves_every_recorded_tick_with_its_grid(recording: Path) -> None:
    rec = read_recording(recording)
    with TestClient(create_replay_app(recording)) as client:
        assert client.get("/").status_code == 200
        summary = client.get(f"/api/replay/{FILE_ID}").json()
        assert summary["ticks"] == rec.ticks == 30 and summary["truncated"] is False
        assert summary["metadata"]["scenario"] == "hallway-25"
        frames = rec.json(topics.FRAME.name)
        for i in (0, 17, 29):
            tick = client.get(f"/api/replay/{FILE_ID}/ticks/{i}").json()
            assert tick["frame"] == frames[i] and tick["plan"]["seq"] == frames[i]["seq"]
            assert tick["grid"]["type"] == "grid"
        assert client.get(f"/api/replay/{FILE_ID}/ticks/30").status_code == 404
        assert client.get("/api/replay/00000000-m1").status_code == 404
        assert client.get("/api/replay/other").status_code == 422  # not a recording id


def test_events_are_the_ticks_where_the_label_changes_or_a_counter_grows(recording: Path) -> None:
    index = ReplayIndex.load(recording)
    labels = [p["maneuver"] for p in index.plans]
    assert index.events["maneuver"] == [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]]
    assert index.events["maneuver"]  # this run changes maneuver at least once
    # counters: rewrite the metrics of a copy to place a collision and two entries
    for m in index.metrics:
        m["metrics"].update(collisions_human=0, personal_space_violations=0)
    index.metrics[7]["metrics"]["collisions_human"] = 1
    for m in index.metrics[8:]:
        m["metrics"]["collisions_human"] = 1
    for k, m in enumerate(index.metrics):
        m["metrics"]["personal_space_violations"] = 0 if k < 3 else (1 if k < 20 else 2)
    events = index._find_events()
    assert events["collision"] == [7] and events["personal_space"] == [3, 20]


def test_a_truncated_recording_replays_and_says_so(recording: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with TestClient(create_replay_app(cut)) as client:
        summary = client.get(f"/api/replay/{FILE_ID}").json()
        assert summary["truncated"] is True and summary["error"]
        assert 0 < summary["ticks"] < 30
        last = client.get(f"/api/replay/{FILE_ID}/ticks/{summary['ticks'] - 1}")
        assert last.status_code == 200 and json.loads(last.content)["frame"]["type"] == "frame"


def test_the_replay_server_checks_host_and_origin_like_the_live_app(recording: Path) -> None:
    with TestClient(create_replay_app(recording)) as client:
        for path in ("/", f"/api/replay/{FILE_ID}", "/static/replay.js"):
            refused = client.get(path, headers={"Host": "evil.com"})
            assert refused.status_code == 421, path  # the live app's answer (app.web.security)
            assert refused.json()["detail"][0]["loc"] == ["header", "host"]
            assert client.get(path, headers={"Host": "localhost:8000"}).status_code == 200
        assert client.post(f"/api/replay/{FILE_ID}", headers={"Origin": "http://evil.com"}).status_code == 403
