"""``GET /api/health``: is the control loop alive and ticking, and is anything degraded
(faults, a held robot, run history)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request

from app.web.routes.deps import RuntimeDep
from app.web.schemas import HealthOut

router = APIRouter(prefix="/api/health", tags=["health"])


def history_problems(request: Request) -> list[str]:
    """Why run history is degraded this session (a corrupt database moved aside, lost writes)."""
    state = request.app.state
    store = getattr(state, "store", None)
    if store is None:
        settings = getattr(state, "settings", None)
        if settings is not None and settings.store:
            return [f"run history unavailable: cannot open the database in {settings.data_dir} (see the log)"]
        return []
    problems: list[str] = store.problems()
    return problems


#: why ``/api/health`` says ``starting``
STARTING_REASON = "control loop starting: no tick yet (the planner may still be compiling); teleop is refused until then"


@router.get("", response_model=HealthOut)
async def health(request: Request, runtime: RuntimeDep) -> HealthOut:
    """``starting`` until the loop's first tick, then ``ok`` or ``degraded`` with the reasons."""
    snap = runtime.snapshot
    reasons = [] if runtime.running else ["control loop not running"]
    reasons += [f"fault: {fault}" for fault in snap.faults]
    if snap.held is not None:
        reasons.append(f"robot held ({snap.held.kind}): {snap.held.reason}")
    reasons += history_problems(request)
    listener = getattr(request.app.state, "estop_listener", None)
    problem = "" if listener is None else listener.problem()
    if problem and problem not in snap.faults:  # before the loop's next tick reports it
        reasons.append(problem)
    status: Literal["starting", "ok", "degraded"] = "degraded" if reasons else "ok"
    if runtime.running and runtime.starting and status == "ok":
        status, reasons = "starting", [STARTING_REASON]
    viz = getattr(request.app.state, "viz", None)
    return HealthOut(
        status=status,
        loop_running=runtime.running,
        seq=snap.seq,
        backend=runtime.backend.name,
        viser_port=None if viz is None else viz.port,
        reasons=reasons,
    )
