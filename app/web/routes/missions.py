"""Missions: ``POST/GET /api/missions``, ``GET/DELETE /api/missions/{id}``.

Goals run in order, one at a time; a goal outside the hallway or inside a wall
is a 422 naming ``goal``; a goal past the queue's cap (``PEEKPASS_MISSION_QUEUE_MAX``
queued or active missions) is a 409.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from app.runtime.errors import Conflict, InvalidRequest, NotSupported
from app.web.routes.deps import RuntimeDep, unprocessable
from app.web.schemas import MissionCreate, MissionOut, Point
from recording.mission import Mission

router = APIRouter(prefix="/api/missions", tags=["missions"])


def mission_out(mission: Mission) -> MissionOut:
    return MissionOut(
        id=mission.mission_id,
        goal=Point(x=mission.goal_x_m, y=mission.goal_y_m),
        tolerance_m=mission.tolerance_m,
        status=mission.status.value,
        demo=mission.demo,
        created_s=mission.created_s,
        started_s=mission.started_s,
        finished_s=mission.finished_s,
        reason=mission.reason,
    )


@router.post("", response_model=MissionOut, status_code=status.HTTP_201_CREATED)
def create_mission(body: MissionCreate, runtime: RuntimeDep) -> MissionOut:
    """Queue a goal; it becomes active when the missions before it finish."""
    try:
        mission = runtime.add_mission(body.goal.x, body.goal.y, body.tolerance_m)
    except InvalidRequest as exc:
        raise unprocessable(exc.field_path, exc.message) from None
    except (NotSupported, Conflict) as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return mission_out(mission)


@router.get("", response_model=list[MissionOut])
def list_missions(runtime: RuntimeDep) -> list[MissionOut]:
    with runtime.lock:
        missions = runtime.missions.all()
    return [mission_out(m) for m in missions]


@router.get("/{mission_id}", response_model=MissionOut)
def get_mission(mission_id: str, runtime: RuntimeDep) -> MissionOut:
    with runtime.lock:
        mission = runtime.missions.get(mission_id)
    if mission is None:
        raise HTTPException(status_code=404, detail=f"no mission {mission_id!r}")
    return mission_out(mission)


@router.delete("/{mission_id}", response_model=MissionOut)
def cancel_mission(mission_id: str, runtime: RuntimeDep) -> MissionOut:
    """Cancel a queued or active mission (finished ones are returned unchanged)."""
    mission = runtime.cancel_mission(mission_id)
    if mission is None:
        raise HTTPException(status_code=404, detail=f"no mission {mission_id!r}")
    return mission_out(mission)
