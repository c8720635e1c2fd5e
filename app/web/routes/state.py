"""``GET /api/state``: the latest tick (pose, mode, maneuver, mission, metrics, drive)."""

from __future__ import annotations

from fastapi import APIRouter

from app.web.routes.deps import RuntimeDep
from app.web.routes.missions import mission_out
from app.web.schemas import DegradedOut, DriveOut, HeldOut, RobotOut, StateOut, Twist
from recording.frames import degraded_dict, failsafe_v_bound
from recording.snapshot import source_label

router = APIRouter(prefix="/api/state", tags=["state"])


@router.get("", response_model=StateOut)
async def get_state(runtime: RuntimeDep) -> StateOut:
    """Read from the published snapshot: never waits for the control loop."""
    snap = runtime.snapshot
    obs, dec = snap.obs, snap.decision
    robot = None
    if obs is not None:
        r = obs.robot
        robot = RobotOut(x=r.x_m, y=r.y_m, theta=r.theta_rad, v=r.v_mps, omega=r.omega_radps)
    return StateOut(
        seq=snap.seq,
        time_s=None if obs is None else obs.time_s,
        backend=runtime.backend.name,
        scenario=snap.scenario,
        robot=robot,
        mode=snap.mode,
        estop=snap.estop,
        on_hold=runtime.governor.on_hold,
        hold_reason=runtime.governor.hold_reason,
        maneuver=str(snap.plan.maneuver),
        reason=snap.plan.reason,
        cost_terms={} if snap.plan.chosen is None else dict(snap.plan.chosen.terms),
        command=None if dec is None else Twist(v=dec.command.v_mps, omega=dec.command.omega_radps),
        source=source_label(dec),
        safety=[] if dec is None else list(dec.reasons),
        mission=None if snap.mission is None else mission_out(snap.mission),
        metrics=snap.metrics,
        planner=snap.planner,
        predictor=snap.predictor,
        drive=DriveOut(
            state=snap.drive.state.value, faults=list(snap.drive.faults), details=snap.drive.details
        ),
        faults=list(snap.faults),
        rate_hz=snap.rate_hz,
        tick_ms=snap.tick_ms,
        compute_ms=snap.plan.compute_ms,
        warnings=list(runtime.warnings()),
        deadline_misses=runtime.deadlines.misses,
        held=None if snap.held is None else HeldOut.model_validate(
            {"kind": str(snap.held.kind), "reason": snap.held.reason}),
        demo=snap.demo,
        failsafe_v_bound_mps=failsafe_v_bound(snap),
        governor_clips=runtime.governor.failsafe_clips,
        governor_admitted_clips=runtime.governor.admitted_clips,
        degraded=None if snap.degraded is None else DegradedOut.model_validate(degraded_dict(snap)),
    )
