"""Path ids are checked against their real format at the route (issue 29: a 300-character run id was a 500).

A malformed id is a 422 naming the path parameter, before any handler runs
(no file name is built from it); a well-formed id that names nothing is a
404. The formats are those the ids are made with: run ids by the run store,
job ids by the tuning store, recording ids by the tuning recorder.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.runtime.missions import MissionQueue
from app.runtime.store import RunRecorder, RunStore
from app.web.ids import JOB_ID_PATTERN, RECORDING_ID_PATTERN, RUN_ID_PATTERN
from app.web.main import create_app
from app.web.tuning_recordings import recording_id
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import EpisodeOutcome
from experiments.tuning.grid import TuningSpec
from experiments.tuning.store import TuningStore
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend

LONG = "a" * 300
MALFORMED = [LONG, "x" * 250, "nope", "..%2F..%2Fetc%2Fpasswd", "3F2A9C1E-m1", "3f2a9c1e-m1.mcap", "%C3%A9t%C3%A9"]
#: (method, path with {id}) of every route that takes a run, job or recording id
RUN_ROUTES = [("GET", "/api/runs/{id}"), ("GET", "/api/runs/{id}/recording")]
JOB_ROUTES = [("GET", "/api/tuning/{id}"), ("DELETE", "/api/tuning/{id}"), ("POST", "/api/tuning/{id}/resume"),
              ("POST", "/api/tuning/{id}/recording")]
RECORDING_ROUTES = [("GET", "/api/replay/{id}"), ("GET", "/api/replay/{id}/ticks/0")]


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    (tmp_path / "recordings").mkdir()  # with the folder there, a 300-character file name is ENAMETOOLONG
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(), planner=GoalPlanner())
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app, raise_server_exceptions=False) as test_client:
        yield test_client


def _call(client: TestClient, method: str, path: str) -> httpx.Response:
    body = {"setting": {"alpha_peek": 0.3}, "seed": 0} if path.endswith("/recording") and "tuning" in path else None
    return client.request(method, path, json=body)


@pytest.mark.parametrize("bad", MALFORMED)
@pytest.mark.parametrize(("method", "path"), RUN_ROUTES + JOB_ROUTES + RECORDING_ROUTES)
def test_a_malformed_id_is_422_never_500(client: TestClient, method: str, path: str, bad: str) -> None:
    answer = _call(client, method, path.format(id=bad))
    assert answer.status_code in (404, 422), answer.text
    if answer.status_code == 422:
        (error,) = answer.json()["detail"]
        assert error["loc"][0] == "path"


@pytest.mark.parametrize(("method", "path"), RUN_ROUTES + JOB_ROUTES + RECORDING_ROUTES)
def test_a_300_character_id_is_a_422_naming_the_parameter(client: TestClient, method: str, path: str) -> None:
    answer = _call(client, method, path.format(id=LONG))
    assert answer.status_code == 422, answer.text
    (error,) = answer.json()["detail"]
    assert error["loc"] in (["path", "run_id"], ["path", "job_id"], ["path", "rec_id"])


def test_well_formed_ids_that_name_nothing_are_404(client: TestClient) -> None:
    for method, path in RUN_ROUTES:
        assert _call(client, method, path.format(id="0123abcd-m7")).status_code == 404
    for method, path in JOB_ROUTES:
        assert _call(client, method, path.format(id="0123456789ab")).status_code == 404
    for method, path in RECORDING_ROUTES:
        for rec in ("0123abcd-m7", "tuning-0123456789abcdef"):
            assert _call(client, method, path.format(id=rec)).status_code == 404


def test_the_patterns_match_the_ids_the_program_makes(tmp_path: Path) -> None:
    store = RunStore(tmp_path)
    try:
        queue = MissionQueue()
        for _ in range(12):
            mission = queue.add(1.0, 0.0, 0.3)
        assert re.fullmatch(RUN_ID_PATTERN, RunRecorder(store).run_id(mission))
    finally:
        store.close()
    spec = TuningSpec(scenario="overtake", ranges=({"name": "alpha_peek", "lo": 0.2, "hi": 0.2, "n": 1},),
                      seeds=(0,))  # type: ignore[arg-type]
    job = TuningStore(tmp_path / "t.sqlite3").create_job(spec)
    assert re.fullmatch(JOB_ID_PATTERN, job.job_id)
    outcome = EpisodeOutcome(EpisodeConfig("overtake", "peek", 0), {}, 0.0)
    rec = recording_id(outcome)
    assert re.fullmatch(RECORDING_ID_PATTERN, rec) and re.fullmatch(RECORDING_ID_PATTERN, "file")
    assert not re.fullmatch(RECORDING_ID_PATTERN, "files") and not re.fullmatch(RUN_ID_PATTERN, LONG)
