"""REST of the tuning workbench: start, watch, one job at a time, cancel, resume, restart, bad inputs, access."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.routes.tuning import TuningIn, _spec
from planner.registry import make_planner
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

TOKEN = "correct-horse-battery-staple-42"
#: overtake reaches its goal in about 8 s of simulated time; episodes take about a second
JOB: dict[str, Any] = {"scenario": "overtake", "seeds": [0], "max_time_s": 12.0,
                       "ranges": [{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": 2}]}


def _runtime(data_dir: Path, **overrides: Any) -> Runtime:
    return Runtime(fast_settings(data_dir=data_dir, demo=False, **overrides), backend=HallwayBackend(),
                   planner=GoalPlanner())


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    runtime = _runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as test_client:
        yield test_client


def _job(n: int) -> dict[str, Any]:
    return {**JOB, "ranges": [{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": n}]}


def _wait_status(client: TestClient, job_id: str, status: str, timeout_s: float = 180.0) -> dict[str, Any]:
    seen: dict[str, Any] = {}

    def reached() -> bool:
        seen.update(client.get(f"/api/tuning/{job_id}").json())
        return seen["status"] == status

    wait_for(reached, timeout_s=timeout_s, step_s=0.2)
    return seen


def test_a_job_runs_to_100_percent_with_one_point_per_setting_and_a_second_job_is_409(client: TestClient) -> None:
    started = client.post("/api/tuning", json=JOB)
    assert started.status_code == 201, started.text
    job = started.json()
    assert (job["status"], job["total"], job["spec"]["planner"]) == ("running", 2, "peek")
    second = client.post("/api/tuning", json=JOB)
    assert second.status_code == 409
    assert second.json()["running"] == job["id"]
    assert client.get("/api/tuning").json()["running"] == job["id"]
    done = _wait_status(client, job["id"], "succeeded")
    assert (done["done"], done["fraction"], done["eta_s"]) == (2, 1.0, None)
    assert [p["setting"] for p in done["points"]] == [{"alpha_peek": 0.1}, {"alpha_peek": 0.5}]
    assert any(p["on_front"] for p in done["points"])
    by_gap = client.get(f"/api/tuning/{job['id']}", params={"safety": "min_distance_m"}).json()
    assert by_gap["safety_measure"] == {"name": "min_distance_m", "label": "minimum distance to a human [m]",
                                        "direction": "max"}
    assert client.delete(f"/api/tuning/{job['id']}").status_code == 409  # finished: nothing to cancel
    assert client.post(f"/api/tuning/{job['id']}/resume").status_code == 409
    assert client.post("/api/tuning", json=JOB).status_code == 201  # the slot is free again


@pytest.mark.parametrize(("change", "loc", "named"), [
    ({"seeds": [1000]}, ["body", "seeds"], "1000"),
    ({"seeds": [-3]}, ["body", "seeds"], "evaluation"),
    ({"ranges": [{"name": "alpha_peek", "lo": 0.1, "hi": 3.0, "n": 2}]}, ["body", "ranges"], "alpha_peek"),
    ({"ranges": [{"name": "warp", "lo": 0.1, "hi": 0.5, "n": 2}]}, ["body", "ranges"], "warp"),
    ({"ranges": [{"name": "alpha_peek", "lo": 0.5, "hi": 0.1, "n": 2}]}, ["body", "ranges", 0], "hi"),
    ({"ranges": [{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": 0}]}, ["body", "ranges", 0, "n"], "1"),
    ({"ranges": []}, ["body", "ranges"], "1"),
    ({"scenario": "moon"}, ["body", "scenario"], "overtake"),
    ({"planner": "warp"}, ["body", "planner"], "peek"),
    ({"human_speeds_mps": [9.0]}, ["body", "human_speeds_mps"], "3.5"),
    ({"colour": "red"}, ["body", "colour"], "Extra"),
])
def test_bad_jobs_are_422_naming_the_field(client: TestClient, change: dict[str, Any], loc: list[Any],
                                           named: str) -> None:
    response = client.post("/api/tuning", json={**JOB, **change})
    assert response.status_code == 422, response.text
    first = response.json()["detail"][0]
    assert first["loc"] == loc
    assert named in first["msg"]
    assert client.get("/api/tuning").json()["jobs"] == []


def test_unknown_jobs_and_measures(client: TestClient) -> None:
    assert client.get("/api/tuning/000000000000").status_code == 404
    assert client.delete("/api/tuning/000000000000").status_code == 404
    assert client.post("/api/tuning/000000000000/resume").status_code == 404
    assert client.get("/api/tuning/nope").status_code == 422  # not a job id
    job = client.post("/api/tuning", json=JOB).json()
    assert client.get(f"/api/tuning/{job['id']}", params={"safety": "speediness"}).status_code == 422


@pytest.mark.slow
def test_a_cancelled_job_keeps_its_episodes_and_resumes_to_the_end(client: TestClient) -> None:
    job = client.post("/api/tuning", json=_job(5)).json()
    wait_for(lambda: client.get(f"/api/tuning/{job['id']}").json()["done"] >= 1, timeout_s=180.0, step_s=0.2)
    cancelled = client.delete(f"/api/tuning/{job['id']}")
    assert cancelled.status_code == 200
    assert cancelled.json()["status"] == "cancelled"
    kept = cancelled.json()["done"]
    assert 1 <= kept < 5
    resumed = client.post(f"/api/tuning/{job['id']}/resume")
    assert resumed.status_code == 200 and resumed.json()["status"] == "running"
    done = _wait_status(client, job["id"], "succeeded")
    assert done["done"] == 5 and len(done["points"]) == 5


@pytest.mark.slow
def test_a_job_under_way_at_shutdown_is_interrupted_and_resumes_after_the_restart(tmp_path: Path) -> None:
    runtime = _runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as first:
        job = first.post("/api/tuning", json=_job(5)).json()
        wait_for(lambda: first.get(f"/api/tuning/{job['id']}").json()["done"] >= 1, timeout_s=180.0, step_s=0.2)
    again = _runtime(tmp_path)
    with TestClient(create_app(again.settings, runtime=again)) as second:
        record = second.get(f"/api/tuning/{job['id']}").json()
        assert record["status"] == "interrupted"
        assert 1 <= record["done"] < 5
        assert second.post(f"/api/tuning/{job['id']}/resume").status_code == 200
        assert _wait_status(second, job["id"], "succeeded")["done"] == 5


def test_other_parameters_take_the_live_values_of_the_same_planner(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(),
                      planner=make_planner("peek"))
    runtime.update_params({"c3": 150.0, "alpha_peek": 0.4})
    spec = _spec(TuningIn.model_validate(JOB), runtime)
    assert spec.planner == "peek"
    assert spec.base_params == {"c3": 150.0, "alpha_peek": 0.4}
    assert spec.configs()[0][1].params == {"c3": 150.0, "alpha_peek": 0.1}


def test_starting_a_job_needs_the_token_and_the_servers_origin(tmp_path: Path) -> None:
    runtime = _runtime(tmp_path, token=TOKEN)
    with TestClient(create_app(runtime.settings, runtime=runtime), client=("127.0.0.1", 50000)) as client:
        assert client.post("/api/tuning", json=JOB).status_code == 401
        auth = {"Authorization": f"Bearer {TOKEN}"}
        evil = client.post("/api/tuning", json=JOB, headers={**auth, "Origin": "http://evil.example"})
        assert evil.status_code == 403
        assert client.get("/api/tuning").json()["jobs"] == []
        started = client.post("/api/tuning", json=JOB, headers=auth)
        assert started.status_code == 201
        assert client.delete(f"/api/tuning/{started.json()['id']}").status_code == 401
