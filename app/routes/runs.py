"""Run history: ``GET /api/runs`` and ``GET /api/runs/{id}``.

Every mission the peek-and-pass planner of Sharma & How ("Look Before You
Leap", MIT) ran, with its scenario, parameters, metrics and outcome, as kept
by ``app.store`` across server restarts. Read-only; newest first.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel
from starlette.requests import HTTPConnection

from app.store import RunRecord, RunStore

router = APIRouter(prefix="/api/runs", tags=["runs"])

RunStatus = Literal["running", "succeeded", "failed", "cancelled", "interrupted"]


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


class RunsOut(BaseModel):
    total: int
    runs: list[RunOut]


def run_out(record: RunRecord) -> RunOut:
    return RunOut(
        id=record.run_id, mission_id=record.mission_id, demo=record.demo,
        status=record.status,  # type: ignore[arg-type]
        goal_x=record.goal_x_m, goal_y=record.goal_y_m, tolerance_m=record.tolerance_m,
        scenario=record.scenario, planner=record.planner, params=record.params,
        metrics=record.metrics, outcome=record.outcome, created_s=record.created_s,
        started_s=record.started_s, finished_s=record.finished_s,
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
    return RunsOut(total=store.count_runs(status), runs=[run_out(r) for r in records])


@router.get("/{run_id}", response_model=RunOut)
def get_run(run_id: str, conn: HTTPConnection) -> RunOut:
    record = get_store(conn).get_run(run_id)
    if record is None:
        raise HTTPException(status_code=404, detail=f"no run {run_id!r}")
    return run_out(record)
