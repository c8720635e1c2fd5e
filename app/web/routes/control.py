"""Operator control: ``POST /api/mode``, ``/api/teleop``, ``/api/estop``, ``/api/estop/reset``.

Arbitration lives in ``safety.SafetyGovernor``: e-stop > drive fault >
teleop > planner. Teleop is hold-to-drive: each command is valid for the
teleop timeout, so a client that goes silent stops the robot; before the
control loop's first tick teleop is a 503 (it could not be used in time). The e-stop
latches; its reset (like any fault) leaves the planner on hold until the
operator resumes it (``POST /api/mode``): no automatic restart.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from app.web.routes.deps import RuntimeDep
from app.web.schemas import EstopOut, ModeIn, ModeOut, TeleopIn, TeleopOut

router = APIRouter(prefix="/api", tags=["control"])


@router.post("/mode", response_model=ModeOut)
async def set_mode(body: ModeIn, runtime: RuntimeDep) -> ModeOut:
    """Choose who drives; also resumes the planner after an e-stop reset."""
    runtime.set_mode(body.mode)
    return ModeOut(mode=runtime.governor.mode, on_hold=runtime.governor.on_hold)


#: the 503 answer to teleop before the control loop's first tick
TELEOP_STARTING = ("the control loop is starting (no tick yet; the planner may still be compiling): "
                   "teleop is not accepted; retry when GET /api/health no longer says 'starting'")


@router.post("/teleop", response_model=TeleopOut,
             responses={503: {"description": "the control loop has not ticked yet (start-up)"}})
async def teleop(body: TeleopIn, runtime: RuntimeDep) -> TeleopOut:
    """Drive by hand; keep sending (e.g. every 100 ms) to keep moving. A 503 during start-up."""
    if runtime.starting:
        # A command now would be stale by the first tick: refuse it instead of dropping it.
        raise HTTPException(status_code=503, detail=TELEOP_STARTING, headers={"Retry-After": "1"})
    runtime.teleop(body.v, body.omega)
    gov = runtime.governor
    return TeleopOut(
        accepted=not gov.estopped,
        valid_for_s=gov.limits.teleop_timeout_s,
        mode=gov.mode,
        estop=gov.estopped,
    )


@router.post("/estop", response_model=EstopOut)
async def estop(runtime: RuntimeDep) -> EstopOut:
    """Latch the e-stop: zero velocity from the next tick on, until reset."""
    runtime.estop()
    gov = runtime.governor
    return EstopOut(estop=gov.estopped, reason=gov.estop_reason, on_hold=gov.on_hold)


@router.post("/estop/reset", response_model=EstopOut)
def estop_reset(runtime: RuntimeDep) -> EstopOut:
    """Clear the e-stop and latched drive faults; the planner stays on hold until resumed."""
    runtime.reset_estop()
    gov = runtime.governor
    return EstopOut(estop=gov.estopped, reason=gov.estop_reason, on_hold=gov.on_hold)
