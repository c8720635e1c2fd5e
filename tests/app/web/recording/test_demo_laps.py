"""Demo laps are recorded each in its own file, from its own first tick to the tick that ends it.

The tick that reaches a lap's goal is that lap's last (its observation is
from that lap); the next lap's file starts in the fresh episode, at the start
of the hallway, never with the previous lap's last frame.
"""

from __future__ import annotations

import json
from pathlib import Path

from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.recordings import recordings_dir
from recording import channels as topics
from recording.reader import is_complete, read_recording
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

#: the demo's goal in the 8 m fake hallway (1 m before the far end) and its tolerance [m]
GOAL_X_M, TOLERANCE_M = 7.0, 1.0
#: where the fake robot starts each episode [m]
START_X_M = 1.0


def test_each_lap_starts_at_the_start_and_ends_at_its_goal(tmp_path: Path) -> None:
    settings = fast_settings(data_dir=tmp_path, demo=True, tick_hz=50.0, record=True)
    runtime = Runtime(settings, backend=HallwayBackend(length_m=8.0), planner=GoalPlanner(speed_mps=3.0))
    with TestClient(create_app(settings, runtime=runtime)) as client:
        store = client.app.state.store  # type: ignore[attr-defined]

        def laps_recorded() -> bool:
            store.flush()
            runs = [r for r in client.get("/api/runs").json()["runs"] if r["status"] == "succeeded"]
            return len(runs) >= 3 and all((r.get("recording") or {}).get("complete") for r in runs)

        wait_for(laps_recorded, timeout_s=40.0, step_s=0.1)
        runs = sorted((r for r in client.get("/api/runs").json()["runs"] if r["status"] == "succeeded"),
                      key=lambda r: r["created_s"])[:3]
    assert [r["demo"] for r in runs] == [True, True, True]
    for run in runs:
        path = recordings_dir(settings) / f"{run['id']}.mcap"
        assert is_complete(path)
        frames = read_recording(path).json(topics.FRAME.name)
        assert len(frames) > 5
        first, last = frames[0], frames[-1]
        # tick 1: the fresh episode at the start of the hallway (not the last lap's arrival at 6+ m)
        assert first["robot"]["x"] < START_X_M + 0.2, run["id"]
        assert first["t"] < 0.1, run["id"]
        # the last tick is the one whose step reached the goal (its observation a step before)
        assert last["robot"]["x"] > GOAL_X_M - TOLERANCE_M - 0.2, run["id"]
        assert [f["t"] for f in frames] == sorted(f["t"] for f in frames)  # one episode per file
        meta = read_recording(path).metadata
        assert json.loads(meta["params"]) is not None and meta["run_id"] == run["id"]
