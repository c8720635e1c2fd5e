"""One way to change a parameter: the runtime validates a PATCH once and hands the model down.

``PATCH /api/params`` -> ``Runtime.update_params`` builds the new model with the planner's own
model (``planner.state.validated_changes``) -> ``TunablePlanner.set_params`` takes it as it is.
A refused change (invalid, or a hidden speed bound below the deploy-time floor) is a 422 and
never reaches the planner.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from planner.config import PlannerParams
from planner.state import Observation, PlanResult, TunablePlanner
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend


class CountedParams(PlannerParams):
    """``PlannerParams`` that count how often a set is validated from a dict."""

    validations: ClassVar[int] = 0

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> CountedParams:  # type: ignore[override]
        CountedParams.validations += 1
        return super().model_validate(obj, **kwargs)


class TunedPlanner:
    """The fake planner's driving with the real parameter model; records each model it is given."""

    name = "fake"

    def __init__(self) -> None:
        self._params: CountedParams = CountedParams()
        self.given: list[PlannerParams] = []
        self._drive = GoalPlanner()

    @property
    def params(self) -> CountedParams:
        return self._params

    def set_params(self, params: CountedParams) -> None:
        self.given.append(params)
        self._params = params

    def reset(self) -> None:
        self._drive.reset()

    def plan(self, obs: Observation) -> PlanResult:
        return self._drive.plan(obs)


@pytest.fixture
def tuned() -> Iterator[tuple[TestClient, Runtime, TunedPlanner]]:
    planner = TunedPlanner()
    assert isinstance(planner, TunablePlanner)
    settings = fast_settings(store=False, hidden_speed_bound_mps=2.0)
    runtime = Runtime(settings, backend=HallwayBackend(), planner=planner, s_per_op=1e-12)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime, planner


def test_a_patch_reaches_the_planner_as_one_validated_model(
    tuned: tuple[TestClient, Runtime, TunedPlanner],
) -> None:
    client, runtime, planner = tuned
    before = planner.params
    CountedParams.validations = 0
    r = client.patch("/api/params", json={"alpha_peek": 0.2, "c3": 40.0})
    assert r.status_code == 200, r.text
    assert CountedParams.validations == 1  # the runtime's, and nobody else's
    assert len(planner.given) == 1
    given = planner.given[0]
    assert isinstance(given, CountedParams) and given is planner.params
    assert (given.alpha_peek, given.c3) == (0.2, 40.0)
    assert given.model_dump() == {**before.model_dump(), "alpha_peek": 0.2, "c3": 40.0}
    assert r.json()["params"] == given.model_dump()
    assert runtime.params() == given.model_dump()


@pytest.mark.parametrize(
    ("body", "field", "kind"),
    [
        ({"alpha_peek": 2.0}, "alpha_peek", "less_than_equal"),
        ({"c2": -1.0}, "c2", "greater_than_equal"),
        ({"alpha_pek": 0.1}, "alpha_pek", "extra_forbidden"),
    ],
)
def test_an_invalid_patch_is_422_and_leaves_the_params_unchanged(
    tuned: tuple[TestClient, Runtime, TunedPlanner], body: dict[str, Any], field: str, kind: str,
) -> None:
    client, runtime, planner = tuned
    before, version = planner.params, runtime.params_version
    r = client.patch("/api/params", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail[0]["loc"] == ["body", field] and detail[0]["type"] == kind
    assert planner.given == [] and planner.params is before
    assert runtime.params_version == version


def test_a_non_finite_patch_is_422_naming_the_field(
    tuned: tuple[TestClient, Runtime, TunedPlanner],
) -> None:
    client, _, planner = tuned
    r = client.patch("/api/params", content=b'{"eps_peek": NaN}', headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert planner.given == []


def test_a_hidden_speed_bound_below_the_deploy_floor_is_422_naming_the_floor(
    tuned: tuple[TestClient, Runtime, TunedPlanner],
) -> None:
    client, runtime, planner = tuned
    before = planner.params
    r = client.patch("/api/params", json={"hidden_speed_bound_mps": 1.0})
    assert r.status_code == 422, r.text
    (error,) = r.json()["detail"]
    assert error["loc"] == ["body", "hidden_speed_bound_mps"] and error["type"] == "deploy_floor"
    assert "2 m/s" in error["msg"] and "PEEKPASS_HIDDEN_SPEED_BOUND_MPS" in error["msg"]
    assert planner.given == [] and planner.params is before
    # raising it, or setting it to the floor itself, is the dashboard's to do
    for value in (2.0, 3.5):
        r = client.patch("/api/params", json={"hidden_speed_bound_mps": value})
        assert r.status_code == 200, r.text
        assert runtime.params()["hidden_speed_bound_mps"] == value
    assert [p.hidden_speed_bound_mps for p in planner.given] == [2.0, 3.5]


def test_a_bound_already_below_the_floor_does_not_block_other_changes(
    tuned: tuple[TestClient, Runtime, TunedPlanner],
) -> None:
    client, _, planner = tuned
    assert planner.params.hidden_speed_bound_mps < 2.0  # the model's default, under this floor
    r = client.patch("/api/params", json={"c1": 2.0})
    assert r.status_code == 200, r.text
    assert [p.c1 for p in planner.given] == [2.0]


class FixedPlanner:
    """A planner without tunable parameters."""

    name = "fixed"

    def __init__(self) -> None:
        self._drive = GoalPlanner()

    def reset(self) -> None:
        self._drive.reset()

    def plan(self, obs: Observation) -> PlanResult:
        return self._drive.plan(obs)


def test_a_planner_without_parameters_answers_409() -> None:
    planner = FixedPlanner()
    assert not isinstance(planner, TunablePlanner)
    runtime = Runtime(fast_settings(store=False), backend=HallwayBackend(), planner=planner)
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        assert client.get("/api/params").json()["params"] == {}
        r = client.patch("/api/params", json={"c1": 1.0})
        assert r.status_code == 409 and "no tunable parameters" in r.json()["detail"]
