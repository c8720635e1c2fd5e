"""Simulator: ``GET /api/scenarios``, ``POST /api/sim/reset`` (simulator backend only) and ``PUT /api/demo``."""

from __future__ import annotations

import importlib
from typing import Any

from fastapi import APIRouter, HTTPException

from app.runtime.errors import NotSupported
from app.web.routes.deps import RuntimeDep, unprocessable
from app.web.schemas import DemoIn, DemoOut, ScenariosOut, SimResetIn, SimResetOut

router = APIRouter(prefix="/api", tags=["simulator"])


def scenario_names() -> list[str]:
    """Scenario names the simulator knows (empty when the simulator is not installed)."""
    try:
        scenarios: Any = importlib.import_module("sim.scenarios").SCENARIOS
    except (ImportError, AttributeError):
        return []
    return [str(name) for name in scenarios]


def _scenario_error() -> type[Exception]:
    try:
        err: type[Exception] = importlib.import_module("sim.scenarios").ScenarioError
    except (ImportError, AttributeError):
        return ValueError
    return err


@router.get("/scenarios", response_model=ScenariosOut)
def list_scenarios(runtime: RuntimeDep) -> ScenariosOut:
    return ScenariosOut(scenarios=scenario_names(), current=runtime.snapshot.scenario)


@router.post("/sim/reset", response_model=SimResetOut)
def reset_sim(body: SimResetIn, runtime: RuntimeDep) -> SimResetOut:
    """Restart the simulated episode; fields left out keep their current values."""
    names = scenario_names()
    if body.scenario is not None and names and body.scenario not in names:
        raise unprocessable(
            ("scenario",), f"unknown scenario {body.scenario!r}; valid: {', '.join(names)}"
        )
    if body.demo is not None:
        runtime.set_demo(body.demo)
    kwargs = body.model_dump(exclude={"demo"}, exclude_none=True)
    try:
        runtime.reset_sim(**kwargs)
    except NotSupported as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    except (_scenario_error(), ValueError) as exc:
        field = "scenario" if "scenario" in str(exc).lower() else next(iter(kwargs), "scenario")
        raise unprocessable((field,), str(exc)) from None
    return SimResetOut(scenario=runtime.snapshot.scenario if not body.scenario else body.scenario,
                       reset=True)


@router.put("/demo", response_model=DemoOut)
def set_demo(body: DemoIn, runtime: RuntimeDep) -> DemoOut:
    """Turn the demo on or off without resetting anything; an operator goal turns it off.

    On, a lap starts once nothing else is queued and the robot can move (an
    episode that ended is restarted for it); off, the running lap goes on.
    """
    runtime.set_demo(body.on)
    return DemoOut(on=runtime.demo)
