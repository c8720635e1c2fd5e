"""Run history: ``GET /api/runs``, ``GET /api/runs/{id}`` and ``GET /api/runs/{id}/recording``.

Every mission the peek-and-pass planner of Sharma & How ("Look Before You
Leap", MIT) ran, with its scenario, parameters, metrics and outcome, as kept
by ``app.store`` across server restarts. Read-only; newest first.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field
from starlette.requests import HTTPConnection

from app.ids import RunId
from app.recording.missions import recording_path
from app.recording.reader import is_complete
from app.store import RunRecord, RunStore

router = APIRouter(prefix="/api/runs", tags=["runs"])

RunStatus = Literal["running", "succeeded", "failed", "cancelled", "interrupted"]


class RecordingOut(BaseModel):
    """The run's MCAP recording (``app.recording``)."""

    bytes: int = Field(description="file size [bytes]")
    complete: bool = Field(description="the writer closed it; False: still being written, or cut "
                                        "short (server killed), readable up to its last flushed chunk")
    url: str = Field(description="where to download it")


class RunOut(BaseModel):
    """One stored run: a mission and its result."""

    id: str
    mission_id: str
    demo: bool
    status: RunStatus
    goal_x: float
    goal_y: float
    tolerance_m: float
    scenario: str
    planner: str
    params: dict[str, Any]
    metrics: dict[str, Any]
    outcome: str
    created_s: float
    started_s: float | None
    finished_s: float | None
    recording: RecordingOut | None = None


class RunsOut(BaseModel):
    total: int
    runs: list[RunOut]


def _recording(conn: HTTPConnection | None, run_id: str) -> RecordingOut | None:
    settings = None if conn is None else getattr(conn.app.state, "settings", None)
    path = None if settings is None else recording_path(settings, run_id)
    if path is None:
        return None
    return RecordingOut(bytes=path.stat().st_size, complete=is_complete(path),
                        url=f"/api/runs/{run_id}/recording")


def run_out(record: RunRecord, conn: HTTPConnection | None = None) -> RunOut:
    return RunOut(
        id=record.run_id, mission_id=record.mission_id, demo=record.demo,
        status=record.status,  # type: ignore[arg-type]
        goal_x=record.goal_x_m, goal_y=record.goal_y_m, tolerance_m=record.tolerance_m,
        scenario=record.scenario, planner=record.planner, params=record.params,
        metrics=record.metrics, outcome=record.outcome, created_s=record.created_s,
        started_s=record.started_s, finished_s=record.finished_s,
        recording=_recording(conn, record.run_id),
    )


def get_store(conn: HTTPConnection) -> RunStore:
    store: RunStore | None = getattr(conn.app.state, "store", None)
    if store is None:
        raise HTTPException(status_code=503, detail="run history is switched off (PEEKPASS_STORE)")
    return store


@router.get("", response_model=RunsOut)
def list_runs(
    conn: HTTPConnection,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
    status: RunStatus | None = None,
) -> RunsOut:
    """Stored runs, newest first; ``status`` filters (e.g. ``interrupted``)."""
    store = get_store(conn)
    records = store.list_runs(limit=limit, offset=offset, status=status)
    return RunsOut(total=store.count_runs(status), runs=[run_out(r, conn) for r in records])


@router.get("/{run_id}", response_model=RunOut)
def get_run(run_id: RunId, conn: HTTPConnection) -> RunOut:
    record = get_store(conn).get_run(run_id)
    if record is None:
        raise HTTPException(status_code=404, detail=f"no run {run_id!r}")
    return run_out(record, conn)


@router.get("/{run_id}/recording", response_class=FileResponse,
            responses={200: {"content": {"application/octet-stream": {}}}, 404: {}})
def get_recording(run_id: RunId, conn: HTTPConnection) -> FileResponse:
    """The run's MCAP file (open it in Foxglove or with ``peekpass replay``)."""
    path = recording_path(conn.app.state.settings, run_id)
    if path is None:
        raise HTTPException(status_code=404, detail=f"no recording of run {run_id!r}")
    return FileResponse(path, media_type="application/octet-stream", filename=path.name)
