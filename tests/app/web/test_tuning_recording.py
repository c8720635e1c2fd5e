"""``POST /api/tuning/{id}/recording``: open one episode of a tuning point as a deterministic recorded re-run."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from app.web.main import create_app
from app.web.tuning_recordings import MAX_REQUESTS, TuningRecordings
from bench.child import ThreadedServer
from recording.reader import read_recording
from tests.app.conftest import wait_for
from tests.app.web.test_tuning_routes import JOB, TOKEN, _runtime, _wait_status

#: one setting, one seed: the smallest job that has an episode to open
ONE: dict[str, Any] = {**JOB, "ranges": [{"name": "alpha_peek", "lo": 0.3, "hi": 0.3, "n": 1}]}


@pytest.fixture
def done(tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, Any]]]:
    runtime = _runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        job = client.post("/api/tuning", json=ONE).json()
        yield client, _wait_status(client, job["id"], "succeeded")


def _body(point: dict[str, Any], run: dict[str, Any]) -> dict[str, Any]:
    return {"setting": point["setting"], "seed": run["seed"], "human_speed_mps": run["human_speed_mps"]}


def test_an_episode_reruns_recorded_to_the_stored_ticks_and_outcome_and_a_second_request_reuses_it(
    done: tuple[TestClient, dict[str, Any]], tmp_path: Path
) -> None:
    client, job = done
    [point] = job["points"]
    [run] = point["runs"]
    assert (run["key"], run["seed"], run["human_speed_mps"]) == (point["keys"][0], 0, None)
    [(_, stored)] = client.app.state.tuning.store.episodes(job["id"])  # type: ignore[attr-defined]
    assert run["outcome"] == stored.metrics["outcome"]

    first = client.post(f"/api/tuning/{job['id']}/recording", json=_body(point, run))
    assert first.status_code == 200, first.text
    rec = first.json()
    assert rec["id"] == f"tuning-{run['key']}"
    assert rec["replay_url"] == f"/static/replay.html?rec={rec['id']}"
    assert (rec["reused"], rec["note"]) == (False, "")
    assert rec["outcome"] == rec["stored_outcome"] == stored.metrics["outcome"]
    assert rec["ticks"] == stored.metrics["ticks"] > 0
    path = tmp_path / "recordings" / f"{rec['id']}.mcap"
    recording = read_recording(path)
    assert (recording.truncated, recording.error) == (False, "")
    assert recording.ticks == rec["ticks"]
    assert recording.metadata["seed"] == "0" and recording.metadata["scenario"] == "overtake"
    assert list((tmp_path / "recordings").iterdir()) == [path]  # no temporary file left

    replay = client.get(f"/api/replay/{rec['id']}")
    assert replay.status_code == 200
    assert replay.json()["ticks"] == rec["ticks"]
    assert client.get(f"/api/replay/{rec['id']}/ticks/{rec['ticks'] - 1}").status_code == 200

    mtime_ns = path.stat().st_mtime_ns
    again = client.post(f"/api/tuning/{job['id']}/recording", json=_body(point, run)).json()
    assert {**again, "reused": False} == rec and again["reused"] is True
    assert path.stat().st_mtime_ns == mtime_ns
    assert client.app.state.tuning.recordings.runs == 1  # type: ignore[attr-defined]


def test_unknown_jobs_and_episodes_are_404_and_bad_bodies_422(done: tuple[TestClient, dict[str, Any]],
                                                              tmp_path: Path) -> None:
    client, job = done
    point, run = job["points"][0], job["points"][0]["runs"][0]
    url = f"/api/tuning/{job['id']}/recording"
    assert client.post("/api/tuning/000000000000/recording", json=_body(point, run)).status_code == 404
    assert client.post("/api/tuning/nope/recording", json=_body(point, run)).status_code == 422
    absent: list[dict[str, Any]] = [{"seed": 7}, {"human_speed_mps": 1.0}, {"setting": {"alpha_peek": 0.4}},
                                    {"setting": {"alpha_peek": 0.3, "eps_peek": 0.0}}]
    for change in absent:
        missing = client.post(url, json={**_body(point, run), **change})
        assert missing.status_code == 404, change
        assert "no finished episode" in missing.json()["detail"]
    bad_bodies: list[tuple[dict[str, Any], str]] = [({"seed": 1000}, "seed"), ({"seed": -1}, "seed"),
                                                     ({"human_speed_mps": -1.0}, "human_speed_mps"),
                                                     ({"colour": "red"}, "colour")]
    for change, loc in bad_bodies:
        bad = client.post(url, json={**_body(point, run), **change})
        assert bad.status_code == 422, change
        assert bad.json()["detail"][0]["loc"] == ["body", loc]
    assert not (tmp_path / "recordings").exists() or not list((tmp_path / "recordings").iterdir())


def test_a_rerun_past_its_time_bound_is_504_and_leaves_no_file(done: tuple[TestClient, dict[str, Any]],
                                                               tmp_path: Path) -> None:
    client, job = done
    point = job["points"][0]
    client.app.state.tuning.recordings.timeout_s = 0.0  # type: ignore[attr-defined]
    response = client.post(f"/api/tuning/{job['id']}/recording", json=_body(point, point["runs"][0]))
    assert response.status_code == 504
    assert list((tmp_path / "recordings").glob("tuning-*")) == []


def test_recording_an_episode_needs_the_token(tmp_path: Path) -> None:
    runtime = _runtime(tmp_path, token=TOKEN)
    with TestClient(create_app(runtime.settings, runtime=runtime), client=("127.0.0.1", 50000)) as client:
        body = {"setting": {"alpha_peek": 0.3}, "seed": 0}
        assert client.post("/api/tuning/any/recording", json=body).status_code == 401
        auth = {"Authorization": f"Bearer {TOKEN}"}
        evil = client.post("/api/tuning/any/recording", json=body, headers={**auth, "Origin": "http://evil.example"})
        assert evil.status_code == 403
        assert client.post("/api/tuning/000000000000/recording", json=body, headers=auth).status_code == 404


@pytest.mark.slow
def test_concurrent_recordings_past_the_bound_are_429_and_other_routes_keep_answering(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    release = threading.Event()
    started: list[int] = []

    def slow_rerun(self: TuningRecordings, outcome: Any, path: Path, deadline: float) -> dict[str, Any]:
        started.append(1)
        release.wait(timeout=60.0)  # a re-run that takes long
        return {"ticks": 1, "outcome": "succeeded", "note": ""}

    monkeypatch.setattr(TuningRecordings, "_rerun", slow_rerun)
    runtime = _runtime(tmp_path)
    app = create_app(runtime.settings, runtime=runtime)
    n = 45
    with ThreadedServer(app) as server, httpx.Client(base_url=server.base_url, timeout=60.0) as http:
        job = http.post("/api/tuning", json=ONE).json()

        def finished() -> bool:
            return bool(http.get(f"/api/tuning/{job['id']}").json()["status"] == "succeeded")

        wait_for(finished, timeout_s=180.0, step_s=0.2)
        point = http.get(f"/api/tuning/{job['id']}").json()["points"][0]
        body = _body(point, point["runs"][0])
        statuses: list[int] = []

        def record() -> None:
            with httpx.Client(base_url=server.base_url, timeout=60.0) as own:
                statuses.append(own.post(f"/api/tuning/{job['id']}/recording", json=body).status_code)

        threads = [threading.Thread(target=record) for _ in range(n)]
        for t in threads:
            t.start()
        try:
            wait_for(lambda: len(statuses) >= n - MAX_REQUESTS, timeout_s=30.0)
            assert statuses.count(429) == n - MAX_REQUESTS  # refused at once, nothing waits
            assert len(started) == 1  # one re-run at a time, the rest of the bound waiting for it
            params = http.get("/api/params", timeout=5.0)  # the thread pool is not exhausted
            assert params.status_code == 200
        finally:
            release.set()
            for t in threads:
                t.join(timeout=60.0)
        assert sorted(statuses) == [200] * MAX_REQUESTS + [429] * (n - MAX_REQUESTS)
