"""Replay a recording in the dashboard: ``peekpass replay FILE`` and the history page's replays.

A recording's ``/dashboard/frame`` channel holds each tick's stream frame
byte for byte and ``/dashboard/grid`` each grid change, so the replay page
(``static/replay.html``) draws them with the live dashboard's own map code
(``static/draw.js``): the same layers, at the tick the timeline shows.

``ReplayIndex`` reads a file once (``recording.reader``) and finds the
events the timeline jumps to: maneuver changes (the plan's label differs
from the previous tick's), collisions and personal-space entries (the
episode metrics' counters grow). ``router`` serves recordings by id:
``file`` for the file of ``peekpass replay``, a run id in the live server.
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, FastAPI, HTTPException, Request
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, Response

from app.settings import Settings, describe_error
from app.web.csp import ContentSecurityPolicy
from app.web.ids import FILE_RECORDING_ID, RecordingId
from app.web.ports import PortUse, serve_bound
from app.web.recordings import recording_path
from app.web.security import AccessControl, AccessPolicy, InsecureBindError, check_bind
from app.web.static import STATIC_DIR
from experiments.errors import UsageError
from recording import channels as topics
from recording.reader import ReadLimits, Recording, read_recording

#: metric counters whose growth marks an event: event name -> metric keys (summed)
EVENT_COUNTERS: dict[str, tuple[str, ...]] = {
    "collision": ("collisions_human", "collisions_wall", "collisions"),
    "personal_space": ("personal_space_violations",),
}
#: the recording id ``peekpass replay`` serves its file under
FILE_ID = FILE_RECORDING_ID


def _counter(metrics: dict[str, Any], keys: tuple[str, ...]) -> float:
    return float(sum(v for k in keys if isinstance(v := metrics.get(k), int | float)))


def _decode(data: bytes, valid: Callable[[Any], bool]) -> Any:
    """The JSON value of one message, None when it is not JSON (or nested too deep) or not ``valid``."""
    try:
        value = json.loads(data)
    except (ValueError, RecursionError):
        return None
    return value if valid(value) else None


def _frame_ok(v: Any) -> bool:
    return isinstance(v, dict) and v.get("type") == "frame" and isinstance(v.get("t", 0.0), int | float | None)


def _plan_ok(v: Any) -> bool:
    if not (isinstance(v, dict) and isinstance(v.get("maneuver"), str)):
        return False
    chosen = v.get("chosen")
    return chosen is None or (isinstance(chosen, dict) and isinstance(chosen.get("terms", {}), dict))


def _metrics_ok(v: Any) -> bool:
    return isinstance(v, dict) and isinstance(v.get("metrics", {}), dict)


def _keyed(messages: list[tuple[int, bytes]]) -> dict[tuple[int, int], bytes]:
    """Messages by (log time, n-th at that time): a tick's channels share its log time."""
    seen: dict[int, int] = {}
    out = {}
    for t_ns, data in messages:
        k = seen.get(t_ns, 0)
        seen[t_ns] = k + 1
        out[(t_ns, k)] = data
    return out


@dataclass
class ReplayIndex:
    """A recording ready to replay.

    Attributes:
        rec: the recording.
        frames: the dashboard frame of each tick (JSON bytes), in tick order.
        times: each tick's frame time ``t`` [s] (None where it has none).
        grid_ticks: ticks at which a grid message was recorded, ascending; ``grids`` holds them.
        plans, metrics: each tick's ``/planner/plan`` and ``/metrics`` message.
        events: event name -> tick indices where it happens (``maneuver``, ``collision``,
            ``personal_space``).
        malformed: messages of those three channels skipped as malformed (not JSON, nested too
            deep, or without what the page needs, e.g. a plan without ``maneuver``), with their tick.
        incomplete: ticks skipped because a channel's message is missing (a truncated file's
            last tick, a damaged chunk's ticks).
    """

    rec: Recording
    frames: list[bytes] = field(default_factory=list)
    times: list[float | None] = field(default_factory=list)
    grid_ticks: list[int] = field(default_factory=list)
    grids: list[bytes] = field(default_factory=list)
    plans: list[dict[str, Any]] = field(default_factory=list)
    metrics: list[dict[str, Any]] = field(default_factory=list)
    events: dict[str, list[int]] = field(default_factory=dict)
    malformed: int = 0
    incomplete: int = 0

    @classmethod
    def load(cls, path: Path, limits: ReadLimits | None = None) -> ReplayIndex:
        """Read ``path`` and pair each tick's frame, plan and metrics; damaged ticks are skipped and counted.

        Raises:
            OSError: the file cannot be read.
            ValueError: it is not MCAP, or ``RecordingTooLarge`` (past ``limits``).
        """
        rec = read_recording(path, limits)
        index = cls(rec=rec)
        frames, plans, metrics = (_keyed(rec.messages.get(t.name, []))
                                  for t in (topics.FRAME, topics.PLAN, topics.METRICS))
        kept: list[int] = []
        for key in sorted(frames.keys() | plans.keys() | metrics.keys()):
            frame_raw, plan_raw, metrics_raw = frames.get(key), plans.get(key), metrics.get(key)
            if frame_raw is None or plan_raw is None or metrics_raw is None:
                index.incomplete += 1
                continue
            values = (_decode(frame_raw, _frame_ok), _decode(plan_raw, _plan_ok), _decode(metrics_raw, _metrics_ok))
            if None in values:
                index.malformed += values.count(None)
                continue
            index.frames.append(frame_raw)
            index.times.append(values[0].get("t"))
            index.plans.append(values[1])
            index.metrics.append(values[2])
            kept.append(key[0])
        for t_ns, data in rec.messages.get(topics.GRID.name, []):
            index.grid_ticks.append(max(0, bisect.bisect_left(kept, t_ns)))
            index.grids.append(data)
        index.events = index._find_events()
        return index

    @property
    def damaged(self) -> bool:
        """Whether anything of the file was skipped (a damaged chunk, message or frame)."""
        r = self.rec
        return bool(r.problems or r.data_crc_mismatch or self.malformed)

    def describe(self) -> str:
        """One line: ticks, complete or truncated, and what was skipped."""
        r = self.rec
        cut = f"truncated (read up to its last complete chunk{': ' + r.error if r.error else ''})"
        parts = [f"{self.ticks} ticks", cut if r.truncated else "complete"]
        if r.corrupt_chunks:
            parts.append(f"{r.corrupt_chunks} damaged chunk{'s' * (r.corrupt_chunks != 1)} skipped")
        if self.malformed:
            parts.append(f"{self.malformed} malformed message{'s' * (self.malformed != 1)} skipped")
        if self.incomplete:
            parts.append(f"{self.incomplete} incomplete tick{'s' * (self.incomplete != 1)} skipped")
        if r.skipped_records:
            parts.append(f"{r.skipped_records} damaged record{'s' * (r.skipped_records != 1)} skipped")
        if r.orphan_messages:
            parts.append(f"{r.orphan_messages} messages of undefined channels skipped")
        if r.data_crc_mismatch:
            parts.append("data section CRC mismatch")
        if r.problems and not (r.corrupt_chunks or r.skipped_records or r.orphan_messages or r.data_crc_mismatch):
            parts.append(r.problems[0])
        return ", ".join(parts)

    def _find_events(self) -> dict[str, list[int]]:
        events: dict[str, list[int]] = {"maneuver": []}
        for i in range(1, len(self.plans)):
            if self.plans[i]["maneuver"] != self.plans[i - 1]["maneuver"]:
                events["maneuver"].append(i)
        for name, keys in EVENT_COUNTERS.items():
            counts = [_counter(m.get("metrics", {}), keys) for m in self.metrics]
            events[name] = [i for i in range(1, len(counts)) if counts[i] > counts[i - 1]]
        return events

    @property
    def ticks(self) -> int:
        return len(self.frames)

    def grid_at(self, tick: int) -> bytes | None:
        """The grid in force at ``tick`` (the latest recorded at or before it)."""
        i = bisect.bisect_right(self.grid_ticks, tick) - 1
        return self.grids[i] if i >= 0 else (self.grids[0] if self.grids else None)

    def summary(self, rec_id: str) -> dict[str, Any]:
        times = self.times[:1] + self.times[-1:]
        return {
            "id": rec_id, "file": self.rec.path.name, "metadata": self.rec.metadata,
            "ticks": self.ticks, "truncated": self.rec.truncated, "error": self.rec.error,
            "events": self.events, "t_first": times[0] if times else None,
            "t_last": times[-1] if times else None,
            "maneuvers": [p["maneuver"] for p in self.plans],
            "damage": {"corrupt_chunks": self.rec.corrupt_chunks, "malformed_messages": self.malformed,
                       "incomplete_ticks": self.incomplete, "skipped_records": self.rec.skipped_records,
                       "orphan_messages": self.rec.orphan_messages,
                       "data_crc_mismatch": self.rec.data_crc_mismatch, "problems": self.rec.problems,
                       "summary": self.describe()},
        }

    def tick_json(self, tick: int) -> bytes:
        """One tick for the page: its frame, the grid in force, plan and metrics."""
        grid = self.grid_at(tick)
        return b"".join([
            b'{"index":', str(tick).encode(), b',"frame":', self.frames[tick],
            b',"grid":', grid if grid is not None else b"null",
            b',"plan":', json.dumps(self.plans[tick]).encode(),
            b',"metrics":', json.dumps(self.metrics[tick]).encode(), b"}",
        ])


class ReplayCache:
    """Loaded recordings by path, reloaded when the file changed (a run still being written).

    Args:
        resolve: recording id -> file, None when there is none.
        size: recordings kept loaded.
        limits: what loading one may decompress (None: ``ReadLimits()``).
    """

    def __init__(self, resolve: Callable[[str], Path | None], size: int = 3,
                 limits: ReadLimits | None = None) -> None:
        self.resolve = resolve
        self.size = size
        self.limits = limits or ReadLimits()
        self._lock = threading.Lock()
        self._loaded: dict[Path, tuple[tuple[float, int], ReplayIndex]] = {}

    def get(self, rec_id: str) -> ReplayIndex:
        """Raises: HTTPException 404 when there is no such recording, 422 when it is not MCAP or
        decompresses past the limits (``RecordingTooLarge``)."""
        path = self.resolve(rec_id)
        if path is None:
            raise HTTPException(status_code=404, detail=f"no recording {rec_id!r}")
        st = path.stat()
        key = (st.st_mtime, st.st_size)
        with self._lock:
            hit = self._loaded.get(path)
            if hit is not None and hit[0] == key:
                return hit[1]
        try:
            index = ReplayIndex.load(path, self.limits)
        except ValueError as exc:
            raise HTTPException(status_code=422, detail=f"{path.name}: {exc}") from None
        with self._lock:
            self._loaded[path] = (key, index)
            while len(self._loaded) > self.size:
                self._loaded.pop(next(iter(self._loaded)))
        return index

    #: recording id -> whether the server is writing that file now (a run in progress)
    writing: Callable[[str], bool] = staticmethod(lambda rec_id: False)
    #: whether the server serves the run history (``/api/runs``; not ``peekpass replay``)
    history: bool = False


def _cache(request: Request) -> ReplayCache:
    cache: ReplayCache | None = getattr(request.app.state, "replays", None)
    if cache is None:
        raise HTTPException(status_code=503, detail="replay is not available")
    return cache


RecId = RecordingId

router = APIRouter(prefix="/api/replay", tags=["replay"])


@router.get("/{rec_id}")
def replay_summary(rec_id: RecId, request: Request) -> dict[str, Any]:
    """A recording's metadata, tick count, truncation and the timeline's events; ``recording``:
    the file is still being written (a run in progress); ``history``: the server has the run history."""
    cache = _cache(request)
    return {**cache.get(rec_id).summary(rec_id), "recording": cache.writing(rec_id), "history": cache.history}


@router.get("/{rec_id}/ticks/{tick}")
def replay_tick(rec_id: RecId, tick: Annotated[int, PathParam(ge=0, le=10_000_000)],
                request: Request) -> Response:
    """One tick: the dashboard frame, the grid in force, the plan and the metrics."""
    index = _cache(request).get(rec_id)
    if tick >= index.ticks:
        raise HTTPException(status_code=404, detail=f"tick {tick} past the last ({index.ticks - 1})")
    return Response(index.tick_json(tick), media_type="application/json")


def create_replay_app(path: Path, limits: ReadLimits | None = None) -> FastAPI:
    """The dashboard in replay mode over one file (``peekpass replay``)."""
    app = FastAPI(title="peekpass replay", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.replays = ReplayCache(lambda rec_id: path if rec_id == FILE_ID else None, limits=limits)
    app.include_router(router)
    guard_replay_app(app)

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "replay.html")

    from fastapi.staticfiles import StaticFiles

    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app


def cli_replay(args: argparse.Namespace) -> int:
    """``peekpass replay FILE``: serve the replay page on loopback (``--host``/``--port``)."""

    path = Path(args.file)
    if not path.is_file():
        raise UsageError(f"no such file: {path}")
    try:
        check_bind(args.host, None)
    except InsecureBindError as exc:
        raise UsageError(str(exc)) from None
    limits = replay_limits()
    try:
        index = ReplayIndex.load(path, limits)  # fail early on a non-MCAP file or one past the limits
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path}: {exc}") from None
    if args.check or index.damaged:
        print(f"peekpass replay: {path}: {index.describe()}", file=sys.stdout if args.check else sys.stderr,
              flush=True)
    if args.check:
        return 0
    state = "truncated (read up to its last complete chunk)" if index.rec.truncated else "complete"
    serve_bound(create_replay_app(path, limits), PortUse("the replay page", args.host, args.port, "--port"),
                lambda port: print(f"peekpass replay of {path} ({index.ticks} ticks, {state}) on "
                                   f"http://{args.host}:{port}/?rec={FILE_ID}", flush=True))
    return 0


def replay_limits() -> ReadLimits:
    """The read limits of ``PEEKPASS_REPLAY_MAX_CHUNK_MB`` / ``PEEKPASS_REPLAY_MAX_FILE_MB``.

    Raises: UsageError naming a bad setting.
    """
    from pydantic import ValidationError

    try:
        return ReadLimits.from_settings(Settings())
    except ValidationError as exc:
        raise UsageError(describe_error(exc)) from None


def mount_replays(app: FastAPI, settings: Any) -> None:
    """Serve the run store's recordings to the replay page of the live dashboard (by run id)."""

    app.state.replays = ReplayCache(lambda run_id: recording_path(settings, run_id),
                                    limits=ReadLimits.from_settings(settings))
    app.include_router(router)
    app.state.replays.history = True

    def writing(run_id: str) -> bool:
        recordings = getattr(app.state, "recordings", None)  # set by the lifespan; None: recording off
        current = None if recordings is None else recordings.recorder.current
        return current is not None and current.key == run_id

    app.state.replays.writing = writing


def guard_replay_app(app: FastAPI) -> None:
    """The live app's Host and Origin rules (no token: loopback names only, so a DNS-rebinding
    page cannot read the recording) and its Content-Security-Policy, in front of ``app``."""

    app.add_middleware(AccessControl, policy=AccessPolicy.build(None))
    app.add_middleware(ContentSecurityPolicy)
