"""The server records each mission to its own MCAP file beside the run store.

Read back with the mcap libraries: one message per tick on the tick channels,
the robot pose and human count of each tick equal to that tick's snapshot,
operator commands on ``/operator``; ``GET /api/runs/{id}/recording`` serves
the file; ``PEEKPASS_RECORD=false`` records nothing; a SIGKILL'd server
leaves a file that reads up to its last flushed chunk and says truncated.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.settings import Settings
from app.web.main import create_app
from app.web.recordings import recordings_dir
from recording import channels as topics
from recording.mission import MissionStatus
from recording.reader import MAGIC, is_complete, read_recording
from recording.snapshot import Snapshot
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.recording.helpers import decode_all

REPO = Path(__file__).resolve().parents[4]


def make_runtime(data_dir: Path, **overrides: Any) -> Runtime:
    settings = fast_settings(data_dir=data_dir, demo=False, tick_hz=50.0, **{"record": True, **overrides})
    return Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner(speed_mps=2.0))


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime, list[Snapshot]]]:
    runtime = make_runtime(tmp_path)
    seen: list[Snapshot] = []
    runtime.subscribe(seen.append)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime, seen


def finished_run(client: TestClient, mission_id: str) -> dict[str, Any]:
    def done() -> bool:
        client.app.state.store.flush()  # type: ignore[attr-defined]
        return any(r["mission_id"] == mission_id and r["status"] == "succeeded"
                   for r in client.get("/api/runs").json()["runs"])

    wait_for(done, timeout_s=10.0, step_s=0.05)
    (run,) = [r for r in client.get("/api/runs").json()["runs"] if r["mission_id"] == mission_id]
    return dict(run)


def test_a_mission_is_recorded_tick_for_tick(served: tuple[TestClient, Runtime, list[Snapshot]]) -> None:
    client, runtime, seen = served
    assert client.patch("/api/params", json={"c3": 2.0}).status_code == 200  # before the mission
    mission = client.post("/api/missions", json={"goal": {"x": 4.0, "y": 0.0}}).json()
    run = finished_run(client, mission["id"])
    path = recordings_dir(runtime.settings) / f"{run['id']}.mcap"
    wait_for(lambda: is_complete(path), timeout_s=10.0)  # closed once the mission is over
    rec = read_recording(path)
    assert not rec.truncated
    # its ticks: every one it was active in, the last being the tick that reached the goal
    mine = [s for s in list(seen) if s.mission is not None and s.mission.mission_id == mission["id"]]
    assert [s.mission.status for s in mine] == [MissionStatus.ACTIVE] * (len(mine) - 1) + [MissionStatus.SUCCEEDED]
    decoded = decode_all(rec)
    plans = decoded[topics.PLAN.name]
    assert [p["seq"] for p in plans] == [s.seq for s in mine]
    for name in topics.TICK_TOPICS:
        assert len(decoded[name]) == len(mine), name
    for snap, tf, scene in zip(mine, decoded[topics.TF.name], decoded[topics.SCENE.name], strict=True):
        assert (tf.translation.x, tf.translation.y) == (snap.obs.robot.x_m, snap.obs.robot.y_m)
        humans = next(e for e in scene.entities if e.id == "humans")
        assert len(humans.cylinders) == len(snap.obs.tracks)
    ops = [op["kind"] for op in decoded[topics.OPERATOR.name]]
    assert ops == ["params", "mission"]  # written first, before the mission's first tick
    assert rec.metadata["run_id"] == run["id"] and rec.metadata["source"] == "server"
    run = client.get(f"/api/runs/{run['id']}").json()  # as listed now the file is closed (not at success)
    assert run["recording"] == {"bytes": path.stat().st_size, "complete": True,
                                "url": f"/api/runs/{run['id']}/recording"}
    body = client.get(run["recording"]["url"])
    assert body.status_code == 200 and body.content == path.read_bytes()
    assert body.content.startswith(MAGIC)
    assert client.get("/api/runs/00000000-m1/recording").status_code == 404
    assert client.get("/api/runs/nope/recording").status_code == 422  # not a run id
    assert client.get("/api/runs/..%2Fruns/recording").status_code == 404  # no such route


def test_record_false_writes_no_file(tmp_path: Path) -> None:
    assert Settings().record is True  # on by default: PEEKPASS_RECORD=false is the way off
    runtime = make_runtime(tmp_path, record=False)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        mission = client.post("/api/missions", json={"goal": {"x": 3.0, "y": 0.0}}).json()
        run = finished_run(client, mission["id"])
        assert run["recording"] is None
    assert not recordings_dir(runtime.settings).exists()


KILLED_SERVER = textwrap.dedent(
    """
    import os, signal, sys, time
    sys.path.insert(0, {repo!r})
    from fastapi.testclient import TestClient
    from app.web.main import create_app
    from app.runtime.loop import Runtime
    from tests.app.conftest import fast_settings, wait_for
    from tests.app.fakes import GoalPlanner, HallwayBackend

    settings = fast_settings(data_dir={data_dir!r}, demo=False, record=True)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner(speed_mps=0.2))
    with TestClient(create_app(settings, runtime=runtime)) as client:
        client.post("/api/missions", json={{"goal": {{"x": 19.0, "y": 0.0}}}})
        deadline = time.monotonic() + 20
        while runtime.snapshot.mission is None or runtime.snapshot.seq < 10:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        seq = runtime.snapshot.seq
        assert client.app.state.recordings.flush()  # every tick up to seq is on disk
        client.app.state.store.flush()
        print("flushed", seq, flush=True)
        time.sleep(0.2)
        if {kill_recorder!r}:
            os.kill(client.app.state.recordings.recorder.pid, signal.SIGKILL)
        os.kill(os.getpid(), signal.SIGKILL)
    """
)


@pytest.mark.slow
def test_a_killed_server_and_recorder_leave_a_readable_truncated_recording(tmp_path: Path) -> None:
    """Both processes die at once (a power cut, the process group killed)."""
    script = KILLED_SERVER.format(repo=str(REPO), data_dir=str(tmp_path), kill_recorder=True)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=REPO)
    assert proc.returncode == -9, proc.stderr
    flushed_seq = int(proc.stdout.split()[1])
    (path,) = recordings_dir(fast_settings(data_dir=tmp_path)).glob("*.mcap")
    rec = read_recording(path)
    assert rec.truncated
    seqs = [p["seq"] for p in rec.json(topics.PLAN.name)]
    assert seqs and flushed_seq in seqs and seqs == sorted(seqs)
    decoded = decode_all(rec)
    assert len(decoded[topics.TF.name]) >= len(seqs)  # every complete chunk decodes
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        (run,) = client.get("/api/runs", params={"status": "interrupted"}).json()["runs"]
        assert run["recording"]["complete"] is False


@pytest.mark.slow
def test_a_killed_server_s_recorder_writes_what_it_has_and_closes_the_file(tmp_path: Path) -> None:
    """Only the server dies: its recorder process sees it gone and closes the file properly."""
    script = KILLED_SERVER.format(repo=str(REPO), data_dir=str(tmp_path), kill_recorder=False)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=REPO)
    assert proc.returncode == -9, proc.stderr
    flushed_seq = int(proc.stdout.split()[1])
    (path,) = recordings_dir(fast_settings(data_dir=tmp_path)).glob("*.mcap")
    wait_for(lambda: is_complete(path), timeout_s=20.0)
    rec = read_recording(path)
    seqs = [p["seq"] for p in rec.json(topics.PLAN.name)]
    assert not rec.truncated and flushed_seq in seqs and seqs == list(range(seqs[0], seqs[-1] + 1))


def test_the_recorder_process_starts_with_the_first_recorded_tick(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 5)
        recorder = client.app.state.recordings.recorder
        assert recorder.pid is None and recorder.ticks_written == 0  # no mission yet: no process
        client.post("/api/missions", json={"goal": {"x": 3.0, "y": 0.0}})
        wait_for(lambda: recorder.ticks_written >= 1, timeout_s=10.0)
        assert recorder.pid is not None and recorder.dropped == 0
