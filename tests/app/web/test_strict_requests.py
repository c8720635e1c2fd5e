"""Request bodies are strict: numbers only (no bools or strings), finite and bounded; bad JSON is located."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from planner.config import PlannerParams
from planner.state import Observation, PlanResult
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend


class ParamsPlanner:
    """The fake planner's driving with the real parameter model, updated as the peek planner does."""

    name = "fake"

    def __init__(self) -> None:
        self.params = PlannerParams()
        self._drive = GoalPlanner()

    def set_params(self, params: PlannerParams) -> None:
        self.params = params

    def reset(self) -> None:
        self._drive.reset()

    def plan(self, obs: Observation) -> PlanResult:
        return self._drive.plan(obs)


@pytest.fixture
def strict_client() -> Iterator[tuple[TestClient, Runtime]]:
    runtime = Runtime(fast_settings(store=False), backend=HallwayBackend(), planner=ParamsPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime


def _send(client: TestClient, method: str, path: str, body: str) -> Any:
    return client.request(method, path, content=body, headers={"content-type": "application/json"})


@pytest.mark.parametrize(
    ("path", "body", "loc"),
    [
        ("/api/teleop", '{"v": true, "omega": 0}', ["body", "v"]),
        ("/api/teleop", '{"v": "1", "omega": 0}', ["body", "v"]),
        ("/api/teleop", '{"v": 0.5, "omega": false}', ["body", "omega"]),
        ("/api/teleop", '{"v": 1e308, "omega": 0}', ["body", "v"]),
        ("/api/missions", '{"goal": {"x": true, "y": 0}}', ["body", "goal", "x"]),
        ("/api/missions", '{"goal": {"x": "3", "y": 0}}', ["body", "goal", "x"]),
        ("/api/missions", '{"goal": {"x": 1e308, "y": 0}}', ["body", "goal", "x"]),
        ("/api/missions", '{"goal": {"x": 3, "y": 0}, "tolerance_m": true}', ["body", "tolerance_m"]),
        ("/api/sim/reset", '{"seed": true}', ["body", "seed"]),
        ("/api/sim/reset", '{"seed": "4"}', ["body", "seed"]),
        ("/api/sim/reset", '{"human_speed": "1.0"}', ["body", "human_speed"]),
        ("/api/sim/reset", '{"demo": "yes"}', ["body", "demo"]),
    ],
)
def test_bools_strings_and_huge_numbers_are_refused(
    strict_client: tuple[TestClient, Runtime], path: str, body: str, loc: list[str]
) -> None:
    client, _ = strict_client
    r = _send(client, "POST", path, body)
    assert r.status_code == 422, r.text
    assert [e["loc"] for e in r.json()["detail"]] == [loc]


def test_a_bool_teleop_never_drives(strict_client: tuple[TestClient, Runtime]) -> None:
    client, runtime = strict_client
    assert _send(client, "POST", "/api/mode", '{"mode": "teleop"}').status_code == 200
    assert _send(client, "POST", "/api/teleop", '{"v": true, "omega": 0}').status_code == 422
    assert runtime.governor._teleop is None  # noqa: SLF001 - no command was taken
    assert _send(client, "POST", "/api/teleop", '{"v": 1, "omega": 0}').status_code == 200
    assert runtime.governor._teleop is not None  # noqa: SLF001


@pytest.mark.parametrize(
    ("body", "field", "kind"),
    [
        ('{"alpha_peek": true}', "alpha_peek", "number_type"),
        ('{"c1": "1"}', "c1", "number_type"),
        ('{"c1": 1e308}', "c1", "less_than_equal"),
        ('{"c3": 1e308}', "c3", "less_than_equal"),
        ('{"psi_samples": false}', "psi_samples", "number_type"),
    ],
)
def test_params_take_numbers_only_and_bounded(
    strict_client: tuple[TestClient, Runtime], body: str, field: str, kind: str
) -> None:
    client, runtime = strict_client
    before = runtime.params()
    r = _send(client, "PATCH", "/api/params", body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert [(e["loc"], e["type"]) for e in detail] == [(["body", field], kind)]
    assert runtime.params() == before


def test_params_still_take_numbers_and_names(strict_client: tuple[TestClient, Runtime]) -> None:
    client, runtime = strict_client
    r = _send(client, "PATCH", "/api/params", '{"c3": 10000, "alpha_peek": 0.5, "predictor": "cv"}')
    assert r.status_code == 200, r.text
    assert (runtime.params()["c3"], runtime.params()["alpha_peek"]) == (10000.0, 0.5)


@pytest.mark.parametrize(
    ("method", "path", "body", "position"),
    [
        ("POST", "/api/teleop", '{"v": 1, "omega": 0', 19),
        ("PATCH", "/api/params", '{"alpha_peek": ', 15),
        ("POST", "/api/missions", '{"goal": {"x": 1,, "y": 0}}', 17),
    ],
)
def test_malformed_json_is_a_422_with_its_position(
    strict_client: tuple[TestClient, Runtime], method: str, path: str, body: str, position: int
) -> None:
    client, _ = strict_client
    r = _send(client, method, path, body)
    assert r.status_code == 422
    [error] = r.json()["detail"]
    assert (error["type"], error["loc"]) == ("json_invalid", ["body", position])
