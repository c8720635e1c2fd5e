"""Run history: missions stored with params, scenario, metrics and outcome; nothing lost.

Restarts keep the history, a killed server leaves its run marked interrupted
at the next start, and a stuck database never slows the control loop.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

import app.runtime.store as store_module
from app.runtime.loop import Runtime
from app.runtime.store import RunStore, owner_alive, process_owner
from app.web.main import create_app
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

REPO = Path(__file__).resolve().parents[3]


def make_runtime(data_dir: Path, **overrides: Any) -> Runtime:
    settings = fast_settings(data_dir=data_dir, demo=False, **overrides)
    return Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner(speed_mps=2.0))


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime]]:
    runtime = make_runtime(tmp_path, tick_hz=50.0)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime


def runs(client: TestClient, **params: Any) -> list[dict[str, Any]]:
    response = client.get("/api/runs", params=params)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["total"] >= len(body["runs"])
    return list(body["runs"])


def wait_for_run(client: TestClient, mission_id: str, status: str) -> dict[str, Any]:
    found: dict[str, Any] = {}

    def done() -> bool:
        client.app.state.store.flush()  # type: ignore[attr-defined]
        for run in runs(client):
            if run["mission_id"] == mission_id and run["status"] == status:
                found.update(run)
                return True
        return False

    wait_for(done, timeout_s=5.0, step_s=0.05)
    return found


def test_a_finished_mission_is_stored_with_its_result(served: tuple[TestClient, Runtime]) -> None:
    client, runtime = served
    client.patch("/api/params", json={"alpha_peek": 0.45})
    mission = client.post("/api/missions", json={"goal": {"x": 3.0, "y": 0.0}}).json()
    run = wait_for_run(client, mission["id"], "succeeded")
    assert run["scenario"] == "fake-hallway" and run["planner"] == "fake"
    assert run["params"]["alpha_peek"] == pytest.approx(0.45)
    assert run["goal_x"] == pytest.approx(3.0) and run["outcome"] == "reached the goal"
    assert run["metrics"]["distance_m"] == pytest.approx(2.0, abs=0.6)
    assert run["metrics"]["time_s"] > 0.5
    assert run["finished_s"] >= run["started_s"] >= run["created_s"]
    assert client.get(f"/api/runs/{run['id']}").json() == run
    missing = client.get("/api/runs/00000000-m1")
    assert missing.status_code == 404 and "00000000-m1" in missing.json()["detail"]
    assert client.get("/api/runs/nope").status_code == 422  # not a run id


def test_cancelled_and_queued_missions_are_stored(served: tuple[TestClient, Runtime]) -> None:
    client, _ = served
    first = client.post("/api/missions", json={"goal": {"x": 18.0, "y": 0.0}}).json()
    second = client.post("/api/missions", json={"goal": {"x": 19.0, "y": 0.0}}).json()
    client.delete(f"/api/missions/{second['id']}")
    client.delete(f"/api/missions/{first['id']}")
    ran = wait_for_run(client, first["id"], "cancelled")
    assert ran["outcome"] == "cancelled by operator" and ran["started_s"] is not None
    never_ran = wait_for_run(client, second["id"], "cancelled")
    assert never_ran["started_s"] is None
    assert [r["id"] for r in runs(client, status="cancelled")] == [never_ran["id"], ran["id"]]
    assert client.get("/api/runs", params={"status": "bogus"}).status_code == 422


def test_history_survives_a_restart_and_shutdown_marks_the_active_run(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        done = client.post("/api/missions", json={"goal": {"x": 2.0, "y": 0.0}}).json()
        wait_for_run(client, done["id"], "succeeded")
        open_run = client.post("/api/missions", json={"goal": {"x": 19.0, "y": 0.0}}).json()
        wait_for_run(client, open_run["id"], "running")
    again = make_runtime(tmp_path)
    with TestClient(create_app(again.settings, runtime=again)) as client:
        by_mission = {r["mission_id"]: r for r in runs(client)}
        assert by_mission[done["id"]]["status"] == "succeeded"
        assert by_mission[open_run["id"]]["status"] == "interrupted"
        assert "shut down" in by_mission[open_run["id"]]["outcome"]


CRASHING_SERVER = textwrap.dedent(
    """
    import os, signal, sys, time
    sys.path.insert(0, {repo!r})
    from fastapi.testclient import TestClient
    from app.web.main import create_app
    from app.runtime.loop import Runtime
    from tests.app.conftest import fast_settings
    from tests.app.fakes import GoalPlanner, HallwayBackend

    settings = fast_settings(data_dir={data_dir!r}, demo=False)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner(speed_mps=0.2))
    with TestClient(create_app(settings, runtime=runtime)) as client:
        client.post("/api/missions", json={{"goal": {{"x": 19.0, "y": 0.0}}}})
        client.app.state.store.flush()
        print("running", flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_a_killed_server_leaves_its_run_marked_interrupted(tmp_path: Path) -> None:
    script = CRASHING_SERVER.format(repo=str(REPO), data_dir=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=REPO)
    assert proc.returncode == -9, proc.stderr
    assert "running" in proc.stdout
    conn = sqlite3.connect(tmp_path / store_module.DB_NAME)
    assert conn.execute("SELECT status FROM runs").fetchall() == [("running",)]
    conn.close()
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        assert client.app.state.store.interrupted_at_start == 1  # type: ignore[attr-defined]
        (run,) = runs(client, status="interrupted")
        assert "crash" in run["outcome"] and run["finished_s"] is not None


def test_runs_of_a_live_server_are_not_marked_interrupted(tmp_path: Path) -> None:
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        first = RunStore(tmp_path)
        first.submit("insert", {
            "id": "s-m1", "mission_id": "m1", "demo": 0, "status": "running", "goal_x_m": 1.0,
            "goal_y_m": 0.0, "tolerance_m": 0.5, "scenario": "x", "planner": "p", "params": "{}",
            "metrics": "{}", "outcome": "", "created_s": 1.0, "started_s": 1.0,
            "finished_s": None, "owner": process_owner(child.pid),
        })
        assert first.flush()
        first.close()
        assert owner_alive(process_owner(child.pid))
        assert RunStore(tmp_path).interrupted_at_start == 0
    finally:
        child.kill()
        child.wait()
    assert not owner_alive(process_owner(child.pid))
    assert RunStore(tmp_path).interrupted_at_start == 1


def test_a_locked_database_never_blocks_the_loop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(store_module, "QUEUE_SIZE", 8)
    runtime = make_runtime(tmp_path, tick_hz=20.0)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        store: RunStore = client.app.state.store  # type: ignore[attr-defined]
        wait_for(lambda: runtime.snapshot.seq >= 2)
        blocker = sqlite3.connect(tmp_path / store_module.DB_NAME, timeout=0.1)
        blocker.execute("BEGIN EXCLUSIVE")
        try:
            seq0 = runtime.snapshot.seq
            # submit never waits for the stuck writer: once the queue is full it drops
            refused = sum(
                not store.submit("finish", {"id": f"none-{i}", "status": "failed", "metrics": "{}",
                                            "outcome": "", "finished_s": 0.0})
                for i in range(30)
            )
            for x in (3.0, 4.0, 5.0):
                assert client.post("/api/missions", json={"goal": {"x": x, "y": 0.0}}).status_code == 201
            # the loop keeps ticking (and recording) while the database stays locked
            wait_for(lambda: runtime.snapshot.seq >= seq0 + 20, timeout_s=20.0)
            still_locked = store.dropped
        finally:
            blocker.rollback()
            blocker.close()
        # at most one batch (the queue's worth plus one) is with the stuck writer, one queued
        assert refused >= 30 - 2 * 8 - 1 and still_locked >= refused
        assert not runtime.snapshot.faults
        assert store.flush()


# -- a corrupt database at start: moved aside, a fresh one, reported -----------------------


def _filled_database(data_dir: Path, count: int = 200) -> Path:
    """A closed, checkpointed run database of ``count`` runs, several pages long."""
    store = RunStore(data_dir)
    for i in range(count):
        store.submit("insert", {
            "id": f"old-{i}", "mission_id": str(i), "demo": 0, "status": "succeeded",
            "goal_x_m": 1.0, "goal_y_m": 0.0, "tolerance_m": 0.5, "scenario": "s" * 200,
            "planner": "fake", "params": "{}", "metrics": "{}", "outcome": "reached the goal",
            "created_s": float(i), "started_s": None, "finished_s": None, "owner": store.owner,
        })
    assert store.flush()
    store.close()
    conn = sqlite3.connect(store.path)
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.close()
    assert store.path.stat().st_size > (count // 20) * 4096
    return store.path


def _truncate(path: Path) -> None:
    with path.open("r+b") as f:
        f.truncate(path.stat().st_size // 2)


def _bad_header(path: Path) -> None:
    with path.open("r+b") as f:
        f.write(b"not a database!\0")


def _bad_page(path: Path) -> None:
    with path.open("r+b") as f:
        f.seek(4096 * 3)
        f.write(b"\xff" * 4096)


def _empty(path: Path) -> None:
    with path.open("r+b") as f:
        f.truncate(0)


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        (_truncate, "malformed"),
        (_bad_header, "not a database"),
        (_bad_page, "page"),
        (_empty, "0 bytes"),
    ],
    ids=["truncated", "bad-header", "bad-page", "zero-bytes"],
)
def test_a_corrupt_database_is_moved_aside_and_reported(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, damage: Any, why: str
) -> None:
    path = _filled_database(tmp_path)
    damage(path)
    damaged = path.read_bytes()
    runtime = make_runtime(tmp_path)
    with caplog.at_level("ERROR", logger="app.runtime.store"), \
            TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        health = client.get("/api/health").json()
        assert health["status"] == "degraded"
        [reason] = health["reasons"]
        assert reason.startswith("run database was corrupt") and why in reason.lower()
        [aside] = tmp_path.glob("runs.sqlite3.corrupt-*")
        assert aside.name in reason
        assert aside.read_bytes() == damaged
        # History is on: the new run lands in the fresh database, the old ones are not mixed in.
        mission = client.post("/api/missions", json={"goal": {"x": 2.0, "y": 0.0}}).json()
        wait_for_run(client, mission["id"], "succeeded")
        assert [r["mission_id"] for r in runs(client)] == [mission["id"]]
    assert [r.getMessage() for r in caplog.records if "corrupt" in r.getMessage()] != []
    reopened = RunStore(tmp_path)
    try:
        assert reopened.problems() == [] and reopened.count_runs() == 1
    finally:
        reopened.close()


def test_a_sound_database_is_left_in_place_and_health_is_ok(tmp_path: Path) -> None:
    _filled_database(tmp_path, count=20)
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        health = client.get("/api/health").json()
        assert (health["status"], health["reasons"]) == ("ok", [])
        assert len(runs(client, limit=100)) == 20
    assert list(tmp_path.glob("runs.sqlite3.corrupt-*")) == []


def test_history_that_cannot_be_opened_is_degraded(tmp_path: Path) -> None:
    blocked = tmp_path / "not-a-dir"
    blocked.write_text("a file where the data directory should be")
    runtime = make_runtime(blocked)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        health = client.get("/api/health").json()
        assert health["status"] == "degraded"
        assert health["reasons"][0].startswith("run history unavailable")
