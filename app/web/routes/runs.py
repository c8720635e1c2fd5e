"""Run history: ``GET /api/runs``, ``GET /api/runs/{id}`` and ``GET /api/runs/{id}/recording``.

Every mission the peek-and-pass planner of Sharma & How ("Look Before You
Leap", MIT) ran, with its scenario, parameters, metrics and outcome, as kept
by ``app.runtime.store`` across server restarts. Read-only; newest first.

A page of 500 runs is about 1 MB of JSON and tens of milliseconds of Python
(SQLite rows, JSON columns, models), all under the GIL the control loop needs
too; 40 clients looping on it starved the loop (issue 29). So ``GET /api/runs``
builds one page at a time (``RunPages``: the rest wait on the event loop, not
on threads), serialises it once with pydantic, and serves the same bytes to
every request for that page until the store commits a write or ``PAGE_TTL_S``
passes (a running run's recording grows).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, Field
from starlette.requests import HTTPConnection

from app.runtime.store import RunRecord, RunStatus, RunStore
from app.web.ids import RunId
from app.web.recordings import recording_path
from recording.reader import is_complete

router = APIRouter(prefix="/api/runs", tags=["runs"])

#: longest time a built page of ``GET /api/runs`` is served again [s]
PAGE_TTL_S = 1.0
#: built pages kept (distinct limit/offset/status queries)
PAGES_KEPT = 16

class RecordingOut(BaseModel):
    """The run's MCAP recording (``app.web.recordings``)."""

    bytes: int = Field(description="file size [bytes]")
    complete: bool = Field(description="the writer closed it; False: still being written, or cut "
                                        "short (server killed), readable up to its last flushed chunk")
    url: str = Field(description="where to download it")


class RunOut(RunRecord):
    """One stored run and where its recording is."""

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
    """The API form of a stored run: the record and its recording, looked up."""
    return RunOut(**dict(record), recording=_recording(conn, record.id))


def get_store(conn: HTTPConnection) -> RunStore:
    store: RunStore | None = getattr(conn.app.state, "store", None)
    if store is None:
        raise HTTPException(status_code=503, detail="run history is switched off (PEEKPASS_STORE)")
    return store


class RunPages:
    """Built pages of ``GET /api/runs`` (JSON bytes), one built at a time.

    A page is reused while the store's ``version`` is the one it was built at
    and it is younger than ``PAGE_TTL_S``; at most ``PAGES_KEPT`` are kept.
    """

    def __init__(self) -> None:
        self.limiter = anyio.CapacityLimiter(1)
        #: pages built (for tests: a flood of one query builds few)
        self.built = 0
        self._pages: OrderedDict[tuple[Any, ...], tuple[int, float, bytes]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: tuple[Any, ...], version: int) -> bytes | None:
        with self._lock:
            page = self._pages.get(key)
        if page is None or page[0] != version or time.monotonic() - page[1] > PAGE_TTL_S:
            return None
        return page[2]

    def put(self, key: tuple[Any, ...], version: int, body: bytes) -> None:
        with self._lock:
            self.built += 1
            self._pages[key] = (version, time.monotonic(), body)
            self._pages.move_to_end(key)
            while len(self._pages) > PAGES_KEPT:
                self._pages.popitem(last=False)


def run_pages(conn: HTTPConnection) -> RunPages:
    """The app's ``RunPages`` (made on first use, on the event loop)."""
    pages: RunPages | None = getattr(conn.app.state, "run_pages", None)
    if pages is None:
        pages = conn.app.state.run_pages = RunPages()
    return pages


@router.get("", response_model=RunsOut)
async def list_runs(
    conn: HTTPConnection,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
    status: RunStatus | None = None,
) -> Response:
    """Stored runs, newest first; ``status`` filters (e.g. ``interrupted``)."""
    store = get_store(conn)
    pages = run_pages(conn)
    key = (limit, offset, status)
    body = pages.get(key, store.version)
    if body is None:
        def build() -> bytes:
            version = store.version
            ready = pages.get(key, version)  # built while this request waited for its turn
            if ready is not None:
                return ready
            records = store.list_runs(limit=limit, offset=offset, status=status)
            page = RunsOut(total=store.count_runs(status), runs=[run_out(r, conn) for r in records])
            built = page.model_dump_json().encode()
            pages.put(key, version, built)
            return built

        body = await anyio.to_thread.run_sync(build, limiter=pages.limiter)
    return Response(content=body, media_type="application/json")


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
