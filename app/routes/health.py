"""``GET /api/health``: is the control loop alive, and is anything degraded (faults, run history)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.routes.deps import RuntimeDep
from app.schemas import HealthOut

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


@router.get("", response_model=HealthOut)
async def health(request: Request, runtime: RuntimeDep) -> HealthOut:
    snap = runtime.snapshot
    reasons = [] if runtime.running else ["control loop not running"]
    reasons += [f"fault: {fault}" for fault in snap.faults]
    reasons += history_problems(request)
    listener = getattr(request.app.state, "estop_listener", None)
    problem = "" if listener is None else listener.problem()
    if problem and problem not in snap.faults:  # before the loop's next tick reports it
        reasons.append(problem)
    viz = getattr(request.app.state, "viz", None)
    return HealthOut(
        status="degraded" if reasons else "ok",
        loop_running=runtime.running,
        seq=snap.seq,
        backend=runtime.backend.name,
        viser_port=None if viz is None else viz.port,
        reasons=reasons,
    )
