"""``GET /api/health``: is the control loop alive."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.routes.deps import RuntimeDep
from app.schemas import HealthOut

router = APIRouter(prefix="/api/health", tags=["health"])


@router.get("", response_model=HealthOut)
async def health(request: Request, runtime: RuntimeDep) -> HealthOut:
    snap = runtime.snapshot
    ok = runtime.running and not snap.faults
    viz = getattr(request.app.state, "viz", None)
    return HealthOut(
        status="ok" if ok else "degraded",
        loop_running=runtime.running,
        seq=snap.seq,
        backend=runtime.backend.name,
        viser_port=None if viz is None else viz.port,
    )
