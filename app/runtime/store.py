"""Run history: missions and their results in an embedded SQLite database.

Each mission the dashboard runs for the peek-and-pass planner of Sharma & How
("Look Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation
in Crowded Hallways") becomes one *run* record: goal, scenario, planner,
parameters in effect, live metrics at its end, and its outcome. The database
is ``runs.sqlite3`` under ``PEEKPASS_DATA_DIR``; it survives restarts.

Nothing here blocks the control loop: the loop only puts small operations on
a bounded queue (``put_nowait``; when the queue is full the operation is
dropped and counted), and one writer thread owns the database connection.
Reads (``GET /api/runs``) open their own connection; WAL mode lets them run
beside the writer.

A run is written as ``running`` when its mission starts. A server that stops
cleanly marks its unfinished runs ``interrupted``; a server that crashes
leaves them ``running``, and the next server to open the database marks every
``running`` run whose owning process is gone as ``interrupted``.

A database file that is corrupt at start (truncated, a bad header, a bad
page, or emptied to 0 bytes) is never silently replaced and never switches
history off: it is moved aside as ``runs.sqlite3.corrupt-<UTC time>`` (with
its ``-wal`` and ``-shm`` files), logged, and a fresh database is started;
``RunStore.problems()`` (shown by ``/api/health`` as ``degraded``) says so
for the rest of the session.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import socket
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from recording.mission import Mission, MissionStatus

if TYPE_CHECKING:
    from app.runtime.loop import Runtime, Snapshot
    from app.settings import Settings

log = logging.getLogger(__name__)

#: database file name under the data directory
DB_NAME = "runs.sqlite3"
#: pending writes kept before new ones are dropped (a full queue never blocks)
QUEUE_SIZE = 10_000
#: SQLite result codes that mean the file is damaged (not locked, not missing)
CORRUPT_CODES = frozenset({"SQLITE_CORRUPT", "SQLITE_NOTADB"})
#: statuses a run record can have
RUN_STATUSES = ("running", "succeeded", "failed", "cancelled", "interrupted")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id          TEXT PRIMARY KEY,
    mission_id  TEXT NOT NULL,
    demo        INTEGER NOT NULL,
    status      TEXT NOT NULL,
    goal_x_m    REAL NOT NULL,
    goal_y_m    REAL NOT NULL,
    tolerance_m REAL NOT NULL,
    scenario    TEXT NOT NULL,
    planner     TEXT NOT NULL,
    params      TEXT NOT NULL,
    metrics     TEXT NOT NULL,
    outcome     TEXT NOT NULL,
    created_s   REAL NOT NULL,
    started_s   REAL,
    finished_s  REAL,
    owner       TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS runs_by_time ON runs (created_s DESC);
"""

_INSERT = """
INSERT OR IGNORE INTO runs (id, mission_id, demo, status, goal_x_m, goal_y_m, tolerance_m,
    scenario, planner, params, metrics, outcome, created_s, started_s, finished_s, owner)
VALUES (:id, :mission_id, :demo, :status, :goal_x_m, :goal_y_m, :tolerance_m,
    :scenario, :planner, :params, :metrics, :outcome, :created_s, :started_s, :finished_s, :owner)
"""

_FINISH = """
UPDATE runs SET status = :status, metrics = :metrics, outcome = :outcome, finished_s = :finished_s
WHERE id = :id AND status = 'running'
"""


def _json_value(value: Any) -> Any:
    """JSON-ready scalar: numpy unwrapped, non-finite floats -> None, others -> text."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def to_json(values: Mapping[str, Any]) -> str:
    """A flat mapping as a strict JSON object (never NaN)."""
    return json.dumps({str(k): _json_value(v) for k, v in values.items()}, allow_nan=False)


def _process_start_ticks(pid: int) -> str:
    """The process start time in clock ticks since boot (Linux), to tell reused pids apart."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    fields = stat.rpartition(")")[2].split()
    return fields[19] if len(fields) > 19 else ""


def process_owner(pid: int | None = None) -> str:
    """``host:pid:start`` naming a live process (this one by default)."""
    pid = os.getpid() if pid is None else pid
    return f"{socket.gethostname()}:{pid}:{_process_start_ticks(pid)}"


def owner_alive(owner: str) -> bool:
    """Whether the process that wrote ``owner`` still runs on this host."""
    host, _, rest = owner.partition(":")
    pid_text, _, start = rest.partition(":")
    if host != socket.gethostname() or not pid_text.isdigit():
        return False
    pid = int(pid_text)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return _process_start_ticks(pid) == start


RunStatus = Literal["running", "succeeded", "failed", "cancelled", "interrupted"]


class RunRecord(BaseModel):
    """One stored run: a mission and its result (``GET /api/runs`` serves these fields as they are)."""

    model_config = ConfigDict(frozen=True)

    id: str = Field(description="unique across restarts (``<server session>-<mission id>``)")
    mission_id: str = Field(description="the mission's id within its server session")
    demo: bool = Field(description="the automatic demo mission")
    status: RunStatus
    goal_x: float = Field(description="goal x in the hallway frame W [m]")
    goal_y: float = Field(description="goal y in the hallway frame W [m]")
    tolerance_m: float
    scenario: str
    planner: str
    params: dict[str, Any] = Field(description="planner parameters when the run started")
    metrics: dict[str, Any] = Field(description="live episode metrics when it ended (empty while running)")
    outcome: str = Field(description="why it ended (empty while running)")
    created_s: float = Field(description="epoch time [s]")
    started_s: float | None
    finished_s: float | None

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> RunRecord:
        """The record of one row of the ``runs`` table (columns named as the fields, but for the goal's)."""
        values = {name: row[_COLUMN_OF.get(name, name)] for name in cls.model_fields}
        for name in _JSON_COLUMNS:
            values[name] = json.loads(values[name])
        return cls.model_validate(values)


#: ``RunRecord`` fields stored under another column name
_COLUMN_OF = {"goal_x": "goal_x_m", "goal_y": "goal_y_m"}
#: columns holding JSON text
_JSON_COLUMNS = ("params", "metrics")


class RunStore:
    """The run database and its writer thread.

    Args:
        data_dir: directory of the database (created when missing).

    Attributes:
        moved_aside: where a corrupt database found at start was moved, if one was.
        corrupt_reason: what was wrong with it.

    Raises:
        sqlite3.Error, OSError: the database cannot be created or opened.
    """

    def __init__(self, data_dir: Path) -> None:
        data_dir.mkdir(parents=True, exist_ok=True)
        self.path = data_dir / DB_NAME
        self.owner = process_owner()
        self.session = uuid.uuid4().hex[:8]
        self.dropped = 0
        self.write_errors = 0
        #: committed write batches so far: a reader's cache of a query is stale once it moves
        self.version = 0
        self.moved_aside: Path | None = None
        self.corrupt_reason: str | None = None
        self._queue: queue.Queue[tuple[str, dict[str, Any]] | threading.Event | None] = (
            queue.Queue(maxsize=QUEUE_SIZE)
        )
        why = self._damage()
        if why is not None:
            self._move_aside(why)
        try:
            self.interrupted_at_start = self._prepare()
        except sqlite3.DatabaseError as exc:
            # Damage the check did not see (it reads every page, so this is rare).
            if self.moved_aside is not None or exc.sqlite_errorname not in CORRUPT_CODES:
                raise
            self._move_aside(str(exc))
            self.interrupted_at_start = self._prepare()
        self._thread = threading.Thread(target=self._write_loop, name="peekpass-store", daemon=True)
        self._thread.start()

    # -- setup ------------------------------------------------------------------
    def _connect(self, readonly: bool = False) -> sqlite3.Connection:
        if readonly:
            conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=2.0)
        else:
            conn = sqlite3.connect(self.path, timeout=5.0)
        conn.row_factory = sqlite3.Row
        return conn

    def _damage(self) -> str | None:
        """What is wrong with the existing database file; None when it is sound or absent."""
        try:
            size = self.path.stat().st_size
        except FileNotFoundError:
            return None
        if size == 0:
            return "the file is empty (0 bytes): it was truncated"
        try:
            conn = sqlite3.connect(f"file:{self.path}?mode=rw", uri=True, timeout=5.0)
            try:
                rows = [str(r[0]) for r in conn.execute("PRAGMA quick_check(3)")]
            finally:
                conn.close()
        except sqlite3.DatabaseError as exc:
            if exc.sqlite_errorname in CORRUPT_CODES:
                return str(exc)
            raise
        return None if rows == ["ok"] else "; ".join(rows)

    def _move_aside(self, why: str) -> None:
        """Rename the damaged database (and its WAL files) with a UTC timestamp."""
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        aside = self.path.with_name(f"{DB_NAME}.corrupt-{stamp}")
        n = 1
        while aside.exists():
            n += 1
            aside = self.path.with_name(f"{DB_NAME}.corrupt-{stamp}-{n}")
        for suffix in ("-wal", "-shm"):
            extra = self.path.with_name(DB_NAME + suffix)
            if extra.exists():
                extra.rename(aside.with_name(aside.name + suffix))
        self.path.rename(aside)
        self.moved_aside, self.corrupt_reason = aside, " ".join(why.split())
        log.error("run database %s is corrupt (%s): moved to %s; started a fresh one; "
                  "its history is not in the dashboard", self.path, self.corrupt_reason, aside.name)

    def problems(self) -> list[str]:
        """What went wrong with the history this session (empty when nothing did)."""
        out = []
        if self.moved_aside is not None:
            out.append(f"run database was corrupt ({self.corrupt_reason}); moved to "
                       f"{self.moved_aside.name}; a fresh one was started")
        if self.write_errors:
            out.append(f"run database: {self.write_errors} write(s) failed; those runs are lost")
        if self.dropped:
            out.append(f"run database: {self.dropped} write(s) dropped (queue full)")
        return out

    def _prepare(self) -> int:
        """Create the schema and mark runs of dead servers interrupted; returns how many."""
        conn = self._connect()
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.executescript(_SCHEMA)
            owners = [r["owner"] for r in
                      conn.execute("SELECT DISTINCT owner FROM runs WHERE status = 'running'")]
            count = 0
            now = time.time()
            for owner in owners:
                if owner == self.owner or owner_alive(owner):
                    continue
                cur = conn.execute(
                    "UPDATE runs SET status = 'interrupted', finished_s = ?, outcome = ? "
                    "WHERE status = 'running' AND owner = ?",
                    (now, "server stopped during the run (crash or kill)", owner),
                )
                count += cur.rowcount
            conn.commit()
        finally:
            conn.close()
        if count:
            log.warning("%d run(s) of a previous server were left running: marked interrupted",
                        count)
        return count

    # -- writing (never blocks) -----------------------------------------------------
    def submit(self, op: str, row: dict[str, Any]) -> bool:
        """Queue a write (``insert`` or ``finish``); False when the queue was full and it was dropped."""
        try:
            self._queue.put_nowait((op, row))
        except queue.Full:
            self.dropped += 1
            log.warning("run store queue full: dropped a %s write (%d dropped)", op, self.dropped)
            return False
        return True

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until every write queued so far is committed; False on timeout."""
        done = threading.Event()
        try:
            self._queue.put(done, timeout=timeout_s)
        except queue.Full:
            return False
        return done.wait(timeout_s)

    def close(self, timeout_s: float = 5.0) -> None:
        """Commit what is queued and stop the writer thread."""
        if not self._thread.is_alive():
            return
        try:
            self._queue.put(None, timeout=timeout_s)
        except queue.Full:
            log.error("run store queue stayed full on close; pending writes are lost")
            return
        self._thread.join(timeout_s)

    def _write_loop(self) -> None:
        conn = self._connect()
        try:
            while True:
                item = self._queue.get()
                batch = [item]
                while not self._queue.empty() and len(batch) < 500:
                    batch.append(self._queue.get_nowait())
                stop = self._write_batch(conn, batch)
                if stop:
                    return
        finally:
            conn.close()

    def _write_batch(self, conn: sqlite3.Connection, batch: list[Any]) -> bool:
        stop = False
        waiters: list[threading.Event] = []
        try:
            for item in batch:
                if item is None:
                    stop = True
                elif isinstance(item, threading.Event):
                    waiters.append(item)
                else:
                    op, row = item
                    conn.execute(_INSERT if op == "insert" else _FINISH, row)
            conn.commit()
            self.version += 1
        except sqlite3.Error:
            self.write_errors += 1
            log.exception("run store write failed (%d failures)", self.write_errors)
            conn.rollback()
        for waiter in waiters:
            waiter.set()
        return stop

    # -- reading --------------------------------------------------------------------
    def list_runs(self, limit: int = 50, offset: int = 0, status: str | None = None) -> list[RunRecord]:
        """Newest first."""
        sql = "SELECT * FROM runs"
        args: list[Any] = []
        if status is not None:
            sql += " WHERE status = ?"
            args.append(status)
        sql += " ORDER BY created_s DESC, rowid DESC LIMIT ? OFFSET ?"
        args += [limit, offset]
        conn = self._connect(readonly=True)
        try:
            return [RunRecord.from_row(r) for r in conn.execute(sql, args)]
        finally:
            conn.close()

    def count_runs(self, status: str | None = None) -> int:
        conn = self._connect(readonly=True)
        try:
            if status is None:
                row = conn.execute("SELECT COUNT(*) FROM runs").fetchone()
            else:
                row = conn.execute("SELECT COUNT(*) FROM runs WHERE status = ?", (status,)).fetchone()
            return int(row[0])
        finally:
            conn.close()

    def get_run(self, run_id: str) -> RunRecord | None:
        conn = self._connect(readonly=True)
        try:
            row = conn.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        finally:
            conn.close()
        return None if row is None else RunRecord.from_row(row)


_OUTCOMES = {
    MissionStatus.SUCCEEDED: "reached the goal",
    MissionStatus.FAILED: "failed",
    MissionStatus.CANCELLED: "cancelled",
}


class RunRecorder:
    """Turns mission status changes of a runtime into run records.

    The runtime calls ``sync`` with its lock held whenever missions may have
    changed (``live=True`` from the control loop, where the backend's metrics
    still describe the episode that just ended); ``on_snapshot`` keeps the
    last published metrics for changes made outside the loop (cancel, reset).

    Args:
        store: where the records go.
    """

    def __init__(self, store: RunStore) -> None:
        self.store = store
        self._seen: dict[str, MissionStatus] = {}
        self._last_metrics: tuple[str, dict[str, Any]] | None = None
        self._unsubscribe: Callable[[], None] | None = None

    def run_id(self, mission: Mission) -> str:
        return f"{self.store.session}-{mission.mission_id}"

    def on_snapshot(self, snapshot: Snapshot) -> None:
        """Snapshot subscriber: remember the active mission's latest metrics (a reference only)."""
        if snapshot.mission is not None:
            self._last_metrics = (snapshot.mission.mission_id, snapshot.metrics)

    def sync(self, runtime: Runtime, live: bool) -> None:
        """Record missions whose status changed since the last call (runtime lock held)."""
        missions = runtime.missions.all()
        for mission in missions:
            before = self._seen.get(mission.mission_id)
            if before is mission.status:
                continue
            self._seen[mission.mission_id] = mission.status
            if mission.status is MissionStatus.QUEUED:
                continue
            if before is None or before is MissionStatus.QUEUED:
                self.store.submit("insert", self._start_row(runtime, mission))
            if mission.status.finished:
                metrics = self._metrics(runtime, mission, live and before is MissionStatus.ACTIVE)
                self.store.submit("finish", self._finish_row(mission, mission.status.value, metrics))
        if len(self._seen) > 2 * len(missions) + 32:
            current = {m.mission_id for m in missions}
            self._seen = {k: v for k, v in self._seen.items() if k in current}

    def interrupt_all(self, runtime: Runtime, reason: str = "server shut down during the run") -> None:
        """Mark the runs of unfinished missions interrupted (clean shutdown)."""
        with runtime.lock:
            for mission in runtime.missions.all():
                if mission.status is MissionStatus.ACTIVE:
                    row = self._finish_row(mission, "interrupted", self._metrics(runtime, mission, True))
                    row["outcome"] = reason
                    self.store.submit("finish", row)

    # -- rows -------------------------------------------------------------------------
    def _start_row(self, runtime: Runtime, mission: Mission) -> dict[str, Any]:
        scenario = runtime.backend.scenario_name or runtime.snapshot.scenario
        return {
            "id": self.run_id(mission), "mission_id": mission.mission_id, "demo": int(mission.demo),
            "status": "running", "goal_x_m": mission.goal_x_m, "goal_y_m": mission.goal_y_m,
            "tolerance_m": mission.tolerance_m, "scenario": str(scenario),
            "planner": runtime.planner_name, "params": to_json(runtime.params()),
            "metrics": "{}", "outcome": "", "created_s": mission.created_s,
            "started_s": mission.started_s, "finished_s": None, "owner": self.store.owner,
        }

    def _finish_row(self, mission: Mission, status: str, metrics: Mapping[str, Any]) -> dict[str, Any]:
        outcome = mission.reason or _OUTCOMES.get(mission.status, status)
        return {"id": self.run_id(mission), "status": status, "metrics": to_json(metrics),
                "outcome": outcome, "finished_s": mission.finished_s or time.time()}

    def _metrics(self, runtime: Runtime, mission: Mission, live: bool) -> Mapping[str, Any]:
        if live:
            try:
                return dict(runtime.backend.metrics())
            except Exception:  # noqa: BLE001 - a record without metrics beats no record
                log.exception("backend metrics failed while recording a run")
        last = self._last_metrics
        if last is not None and last[0] == mission.mission_id:
            return last[1]
        return {}

    def close(self, runtime: Runtime) -> None:
        """Detach from the runtime (after its loop stopped), mark unfinished runs, close the store."""
        if runtime.recorder is self:
            runtime.recorder = None
        if self._unsubscribe is not None:
            self._unsubscribe()
        self.interrupt_all(runtime)
        self.store.close()

    def attach(self, runtime: Runtime) -> None:
        """Hook into a runtime: mission changes and published snapshots."""
        runtime.recorder = self
        self._unsubscribe = runtime.subscribe(self.on_snapshot)


def open_recorder(settings: Settings, runtime: Runtime) -> tuple[RunStore | None, RunRecorder | None]:
    """Open the run store of ``settings.data_dir`` and attach a recorder to ``runtime``.

    A store that cannot be opened is logged and skipped: the robot runs without history.
    """
    if not settings.store:
        return None, None
    try:
        store = RunStore(Path(settings.data_dir))
    except (OSError, sqlite3.Error):
        log.exception("run history unavailable: cannot open %s", settings.data_dir)
        return None, None
    recorder = RunRecorder(store)
    recorder.attach(runtime)
    return store, recorder
