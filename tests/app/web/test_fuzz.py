"""Fuzz the REST API from its own OpenAPI schema (schemathesis), plus hand-made bad bodies.

Every operation gets a bounded number of generated requests, valid and not:
no 5xx ever, successful answers match their declared schema, and every error
is JSON that names the field at fault (``loc``) or the resource (``detail``).
The app runs the real simulator backend, so scenario and reset validation
are the real ones.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode, openapi
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

from app.runtime.loop import Runtime
from app.web.main import create_app
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner

#: generated requests per operation (18 operations: ~1-2 s each on a busy core)
MAX_EXAMPLES = 25

schema = openapi.from_dict(create_app(fast_settings(store=False)).openapi())


def _sim_backend() -> Any:
    from sim.backend import SimBackend

    return SimBackend(scenario="hallway-25", seed=3)


@pytest.fixture(scope="module")
def fuzz_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, Runtime]]:
    data_dir: Path = tmp_path_factory.mktemp("fuzz-data")
    runtime = Runtime(fast_settings(data_dir=data_dir, tick_hz=10.0), backend=_sim_backend(),
                      planner=GoalPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime), raise_server_exceptions=False) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        yield client, runtime


def check_error_names_the_field(response: Any) -> None:
    """An error answer is JSON naming what was wrong."""
    assert response.headers["content-type"].startswith("application/json"), response.text
    body = response.json()
    detail = body["detail"]
    if isinstance(detail, list):
        assert detail, body
        for item in detail:
            loc = item["loc"]
            assert isinstance(loc, list) and loc, body
            assert isinstance(item["msg"], str) and item["msg"], body
    else:
        assert isinstance(detail, str) and detail.strip(), body


def send(client: TestClient, case: Any) -> Any:
    kwargs = case.as_transport_kwargs(base_url="http://testserver")
    if "data" in kwargs:
        kwargs["content"] = kwargs.pop("data")
    kwargs.pop("allow_redirects", None)
    if not kwargs.get("cookies"):
        kwargs.pop("cookies", None)
    return client.request(**kwargs)


@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_api_never_fails_and_names_bad_fields(
    case: schemathesis.Case, fuzz_client: tuple[TestClient, Runtime]
) -> None:
    client, runtime = fuzz_client
    response = send(client, case)
    case.validate_response(response, checks=[not_a_server_error])
    if response.status_code < 400:
        case.validate_response(response, checks=[response_schema_conformance])
    else:
        check_error_names_the_field(response)
    assert runtime.running


#: operations (and generation modes) whose requests must reach success, 422 and 404 answers
#: (a free-form path parameter has no invalid form: only valid ids are drawn for it)
REACH = (
    ("PATCH", "/api/params", (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)),
    ("POST", "/api/missions", (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)),
    ("GET", "/api/missions/{mission_id}", (GenerationMode.POSITIVE,)),
)


def test_the_fuzzer_reaches_both_success_and_rejection(
    fuzz_client: tuple[TestClient, Runtime],
) -> None:
    """The generated requests exercise both sides of validation (or the fuzz test above
    proves little): drawn here, on their own, so this test runs and can fail alone."""
    client, _ = fuzz_client
    seen: list[int] = []
    for method, path, modes in REACH:
        operation = schema[path][method]
        for mode in modes:

            @given(case=operation.as_strategy(generation_mode=mode))
            @settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True,
                      suppress_health_check=list(HealthCheck), database=None)
            def draw(case: schemathesis.Case) -> None:
                seen.append(send(client, case).status_code)

            draw()
    assert any(code < 300 for code in seen), seen
    assert sum(code == 422 for code in seen) >= 20, seen
    assert 404 in seen, seen
    assert not any(code >= 500 for code in seen), seen


# -- bodies schemathesis does not write: NaN/inf tokens, broken JSON, huge, wrong types ---

BAD_BODIES: list[tuple[str, str, bytes, str]] = [
    ("POST", "/api/teleop", b'{"v": NaN, "omega": 0.0}', "v"),
    ("POST", "/api/teleop", b'{"v": 0.1, "omega": Infinity}', "omega"),
    ("POST", "/api/teleop", b'{"v": 1e999, "omega": 0}', "v"),
    ("POST", "/api/missions", b'{"goal": {"x": -Infinity, "y": 0}}', "x"),
    ("POST", "/api/missions", b'{"goal": {"x": 5, "y": 0}, "tolerance_m": NaN}', "tolerance_m"),
    ("POST", "/api/missions", b'{"goal": {"x": 5, "y": 0}', "body"),
    ("POST", "/api/missions", b'{"goal": [5, 0]}', "goal"),
    ("PATCH", "/api/params", b'{"alpha_peek": NaN}', "alpha_peek"),
    ("PATCH", "/api/params", b'{"alpha_peek": "0.3; DROP TABLE runs"}', "alpha_peek"),
    ("PATCH", "/api/params", b'[1, 2, 3]', "body"),
    ("POST", "/api/sim/reset", b'{"human_speed": Infinity}', "human_speed"),
    ("POST", "/api/sim/reset", b'{"scenario": "hallway-9999"}', "scenario"),
    ("POST", "/api/sim/reset", b'{"scenario": null, "seed": -1}', "seed"),
    ("POST", "/api/mode", b'{"mode": "\\u0000auto"}', "mode"),
    ("PUT", "/api/planner", b'{"name": "../../etc/passwd"}', "name"),
    # near the 64 KiB body cap (larger bodies are a 413: tests/app/web/test_http_guard.py)
    ("POST", "/api/missions", b'{"goal": {"x": 5, "y": 0}, "pad": "' + b"A" * 60_000 + b'"}',
     "pad"),
]


@pytest.mark.parametrize(("method", "path", "body", "field"), BAD_BODIES,
                         ids=[f"{m} {p} {f}" for m, p, _, f in BAD_BODIES])
def test_bad_bodies_are_422_naming_the_field_and_change_nothing(
    fuzz_client: tuple[TestClient, Runtime], method: str, path: str, body: bytes, field: str
) -> None:
    client, runtime = fuzz_client
    before_params = client.get("/api/params").json()
    before_missions = client.get("/api/missions").json()
    response = client.request(method, path, content=body,
                              headers={"Content-Type": "application/json"})
    assert response.status_code == 422, response.text[:300]
    check_error_names_the_field(response)
    detail = response.json()["detail"]
    assert any(field in [str(p) for p in item["loc"]] for item in detail), detail
    json.dumps(response.json(), allow_nan=False)  # the echoed input is strict JSON too
    assert client.get("/api/params").json() == before_params
    assert client.get("/api/missions").json() == before_missions
    state = client.get("/api/state").json()
    assert state["scenario"] == "hallway-25"
    assert state["robot"] is not None and all(math.isfinite(state["robot"][k]) for k in "xy")
    assert runtime.running
