"""Durability and retention: time-based chunk flushes, truncated files, the size cap."""

from __future__ import annotations

import os
import time
from pathlib import Path

from app.settings import Settings
from app.web.recordings import enforce_cap
from backend import DriveState, DriveStatus
from experiments.episode import run_episode
from planner.state import PlanResult
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import is_complete, read_recording
from recording.recorder import FileSpec, Recorder
from recording.snapshot import Snapshot
from tests.app.conftest import wait_for
from tests.recording.helpers import decode_all


def bare_snapshot(seq: int) -> Snapshot:
    return Snapshot(seq=seq, wall_s=1_700_000_000.0 + seq * 0.1, obs=None, plan=PlanResult.stopped("x"),
                    decision=None, mode="auto", estop=False, drive=DriveStatus(state=DriveState.IDLE),
                    faults=(), mission=None, metrics={}, params={}, params_version=1, planner="p",
                    predictor="", scenario="s")


def test_chunks_reach_the_disk_by_time_without_a_close_or_flush_call(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    recorder = Recorder(Settings(viser=False), flush_period_s=0.05)
    recorder.open(FileSpec("k", path, {"scenario": "s"}))
    for seq in range(1, 6):
        assert recorder.submit(bare_snapshot(seq))
    # no flush(), no close(): the writer thread's timer alone must write the chunk
    wait_for(lambda: path.exists() and read_recording(path).ticks == 5, timeout_s=10.0, step_s=0.05)
    rec = read_recording(path)
    assert rec.truncated and not is_complete(path)  # still open: no footer yet
    assert [p["seq"] for p in rec.json(topics.PLAN.name)] == [1, 2, 3, 4, 5]
    recorder.close()
    assert is_complete(path) and not read_recording(path).truncated


def test_a_file_cut_mid_chunk_reads_up_to_the_cut_and_says_truncated(tmp_path: Path) -> None:
    path = tmp_path / "whole.mcap"
    hook = EpisodeRecorder(path)
    hook.recorder.flush_period_s = 0.0  # a chunk per tick, so the cut leaves whole chunks before it
    try:
        run_episode("hallway-25", "blind", seed=1, max_time_s=1.0, on_tick=hook)
    finally:
        hook.close()
    whole = read_recording(path)
    assert not whole.truncated and whole.ticks == 10
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) * 6 // 10])
    rec = read_recording(cut)
    assert rec.truncated and rec.error
    assert 1 <= rec.ticks < whole.ticks
    assert rec.json(topics.PLAN.name) == whole.json(topics.PLAN.name)[: rec.ticks]
    assert rec.metadata == whole.metadata
    decoded = decode_all(rec)
    assert len(decoded[topics.TF.name]) >= rec.ticks - 1


def test_the_size_cap_deletes_the_oldest_first_and_keeps_the_open_file(tmp_path: Path) -> None:
    now = time.time()
    for i, name in enumerate(["a", "b", "c", "d"]):
        p = tmp_path / f"{name}.mcap"
        p.write_bytes(b"x" * 1000)
        os.utime(p, (now - 100 + i, now - 100 + i))  # a oldest ... d newest
    (tmp_path / "notes.txt").write_bytes(b"y" * 5000)  # not a recording: never counted or deleted
    deleted = enforce_cap(tmp_path, max_bytes=2500, keep=tmp_path / "a.mcap")
    assert [p.name for p in deleted] == ["b.mcap", "c.mcap"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap", "d.mcap", "notes.txt"]
