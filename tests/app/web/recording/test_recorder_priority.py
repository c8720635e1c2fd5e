"""The recorder process runs below every normal task (issue 34, items 3 and 5), and records every tick.

Its conversion is about 7 ms of CPU a tick; at niceness 10 it still took its
share of a busy core beside the control loop. Lowering its own priority needs
no privilege, so the child puts itself on ``SCHED_IDLE`` where Linux has it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from app.settings import Settings
from recording import channels as topics
from recording.process import RecorderProcess
from recording.reader import read_recording
from recording.recorder import FileSpec
from tests.app.web.recording.test_durability import bare_snapshot


@pytest.mark.skipif(sys.platform != "linux", reason="SCHED_IDLE is Linux's")
def test_the_recorder_child_runs_at_the_idle_policy_and_writes_every_tick_in_order(tmp_path: Path) -> None:
    recorder = RecorderProcess(Settings(viser=False))
    spec = FileSpec("k", tmp_path / "k.mcap", {"scenario": "s"})
    try:
        for seq in range(1, 31):
            assert recorder.submit(bare_snapshot(seq), spec)
        assert recorder.flush(timeout_s=30.0)
        pid = recorder.pid
        assert pid is not None
        # lowering one's own priority needs no privilege: on Linux it is always the idle policy
        assert os.sched_getscheduler(pid) == os.SCHED_IDLE
        assert os.sched_getscheduler(0) != os.SCHED_IDLE, "only the child is lowered, never the server"
    finally:
        recorder.close()
    rec = read_recording(spec.path)
    assert not rec.truncated
    assert [p["seq"] for p in rec.json(topics.PLAN.name)] == list(range(1, 31))
    assert recorder.dropped == 0
