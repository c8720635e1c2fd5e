"""Slider ranges come from the parameter model's schema, never clamp the value in effect."""

from __future__ import annotations

import math

import pytest
from fastapi.testclient import TestClient
from pydantic import BaseModel, Field

from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.param_ranges import param_range, slider_ranges, symlog_position, symlog_value
from planner.config import NOPEEK_C3, PlannerParams
from tests.app.conftest import fast_settings
from tests.app.fakes import HallwayBackend


class Bounds(BaseModel):
    bounded: float = Field(default=0.2, gt=0.0, le=1.0, description="both bounds")
    open_top: float = Field(default=3.0, ge=0.0)
    unbounded: float = -2.0
    weight: float = Field(default=200.0, ge=0.0, le=1.0e5)
    count: int = Field(default=5, ge=1, le=9)
    optional: float | None = Field(default=None, gt=0.0, le=50.0)
    name: str = "x"


def _range(name: str, value: float | None = None):  # type: ignore[no-untyped-def]
    prop = Bounds.model_json_schema()["properties"][name]
    return param_range(name, prop, value)


def test_bounds_come_from_the_schema_and_an_exclusive_bound_moves_in_a_step() -> None:
    r = _range("bounded", 0.2)
    assert r is not None and r.bounded == (True, True)
    assert r.maximum == 1.0 and r.minimum == pytest.approx(r.step) and r.step == pytest.approx(0.01)
    assert r.scale == "linear" and r.description == "both bounds"


def test_a_missing_bound_is_guessed_wide_enough_for_the_value() -> None:
    r = _range("open_top", 3.0)
    assert r is not None and r.bounded == (True, False)
    assert (r.minimum, r.maximum) == (0.0, 30.0)
    assert _range("open_top", 500.0).maximum == 5000.0  # type: ignore[union-attr]
    u = _range("unbounded", -2.0)
    assert u is not None and u.bounded == (False, False)
    assert u.minimum < -2.0 < u.maximum


def test_a_value_beyond_the_schema_bound_widens_the_range() -> None:
    r = _range("weight", 2.0e5)  # the model would refuse it, but a slider must not clamp what is shown
    assert r is not None and r.maximum == 2.0e5


def test_decades_above_zero_get_a_symmetric_log_scale() -> None:
    r = _range("weight", 200.0)
    assert r is not None and r.scale == "symlog" and (r.minimum, r.maximum) == (0.0, 1.0e5)
    for x in (0.0, 0.5, 1.0, 200.0, 1.0e4, -3.0):
        assert symlog_value(symlog_position(x)) == pytest.approx(x)
    # half the slider is below 300, half above: decades, not a linear squeeze
    assert symlog_position(300.0) / symlog_position(1.0e5) == pytest.approx(0.5, abs=0.01)


def test_integers_step_by_one_and_non_numbers_get_no_slider() -> None:
    c = _range("count", 5)
    assert c is not None and c.kind == "integer" and c.step == 1.0 and c.scale == "linear"
    o = _range("optional", None)
    assert o is not None and o.maximum == 50.0
    assert _range("name") is None


def test_nopeek_ranges_hold_c3_at_1e4() -> None:
    ranges = {r.name: r for r in slider_ranges(PlannerParams(c3=NOPEEK_C3))}
    assert list(ranges) == ["alpha_peek", "eps_peek", "alpha_coll", "c1", "c2", "c3"]
    c3 = ranges["c3"]
    assert c3.minimum <= NOPEEK_C3 <= c3.maximum and c3.scale == "symlog"
    assert all(math.isfinite(r.maximum) for r in ranges.values())


def test_schema_route_serves_the_active_planners_ranges() -> None:
    runtime = Runtime(fast_settings(planner="nopeek", tick_hz=5.0), backend=HallwayBackend())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        body = client.get("/api/params/schema").json()
    assert body["planner"] == "nopeek"
    sliders = {s["name"]: s for s in body["sliders"]}
    assert sliders["c3"]["maximum"] >= NOPEEK_C3 and sliders["c3"]["scale"] == "symlog"
    schema_c3 = body["json_schema"]["properties"]["c3"]
    assert sliders["c3"]["minimum"] == schema_c3["minimum"]
    if "maximum" in schema_c3:
        assert sliders["c3"]["maximum"] == max(schema_c3["maximum"], NOPEEK_C3)
