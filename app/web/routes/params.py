"""Planner parameters and the active planner.

``GET /api/params``, ``PATCH /api/params`` (partial update, e.g. alpha_peek,
eps_peek, c1, c2, c3; returns the full new set, effective on the next tick);
``GET /api/planner``, ``PUT /api/planner`` (choose a planner by name);
``GET /api/params/schema`` (slider ranges from the parameter model's schema).
Validation belongs to the planner's own parameter model (``Runtime.update_params``
builds the new set once); a bad value is a 422 naming the field, and so is a hidden
speed bound below the deploy-time floor (``PEEKPASS_HIDDEN_SPEED_BOUND_MPS``). A set whose estimated tick cost exceeds half the tick period
(``app.runtime.tick_budget``) is a 422 naming the fields that drive the cost.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from pydantic import ValidationError

from app.runtime.errors import NotSupported, ParamRefused
from app.runtime.tick_budget import TooCostly
from app.web.param_ranges import ParamsSchemaOut, slider_ranges
from app.web.routes.deps import RuntimeDep, unprocessable
from app.web.schemas import ParamsOut, PlannerIn, PlannerOut
from planner.registry import UnknownPlannerError, available_planners
from recording.snapshot import planner_params_model

router = APIRouter(prefix="/api", tags=["params"])

ParamsPatch = Annotated[
    dict[str, float | int | bool | str],
    Body(examples=[{"alpha_peek": 0.2, "eps_peek": 0.05}]),
]


def _params_out(runtime: RuntimeDep, params: dict[str, Any] | None = None) -> ParamsOut:
    """Plain reads (no lock), so a GET never waits for a planning tick."""
    return ParamsOut(
        planner=runtime.planner_name,
        version=runtime.params_version,
        params=runtime.params() if params is None else params,
    )


@router.get("/params", response_model=ParamsOut)
def get_params(runtime: RuntimeDep) -> ParamsOut:
    return _params_out(runtime)


@router.patch("/params", response_model=ParamsOut)
def patch_params(changes: ParamsPatch, runtime: RuntimeDep) -> ParamsOut:
    """Change some parameters; the planner's own model validates them (unknown names and
    non-finite numbers are refused), the runtime checks them once, this only translates the error."""
    with runtime.lock:
        try:
            params = runtime.update_params(dict(changes))
        except NotSupported as exc:
            raise HTTPException(status_code=409, detail=str(exc)) from None
        except TooCostly as exc:  # each field that drives the estimated tick cost
            raise HTTPException(status_code=422, detail=[
                {"loc": ["body", name], "msg": str(exc), "type": "tick_budget"}
                for name in exc.fields
            ]) from None
        except ParamRefused as exc:
            raise unprocessable((exc.field,), exc.message, "deploy_floor") from None
        except ValidationError as exc:
            errors = exc.errors()
            first = errors[0] if errors else {"loc": (), "msg": str(exc), "type": "value_error"}
            loc = tuple(first.get("loc", ())) or ("params",)
            name = ".".join(str(p) for p in loc)
            raise unprocessable(loc, f"{name}: {first.get('msg', 'invalid')}",
                                str(first.get("type", "value_error"))) from None
        return _params_out(runtime, params)


@router.get("/planner", response_model=PlannerOut)
def get_planner(runtime: RuntimeDep) -> PlannerOut:
    return PlannerOut(name=runtime.planner_name, available=available_planners())


@router.put("/planner", response_model=PlannerOut)
def put_planner(body: PlannerIn, runtime: RuntimeDep) -> PlannerOut:
    """Switch to another registered planner (its parameters start at their defaults)."""
    try:
        name = runtime.set_planner(body.name)
    except UnknownPlannerError as exc:
        raise unprocessable(("name",), str(exc)) from None
    return PlannerOut(name=name, available=available_planners())


@router.get("/params/schema", response_model=ParamsSchemaOut)
def get_params_schema(runtime: RuntimeDep) -> ParamsSchemaOut:
    """Slider ranges of the active planner's parameters, from its model's JSON Schema
    (``app.web.param_ranges``), and that schema itself."""
    model = planner_params_model(runtime.planner)
    return ParamsSchemaOut(
        planner=runtime.planner_name,
        sliders=slider_ranges(model),
        json_schema={} if model is None else type(model).model_json_schema(),
    )
