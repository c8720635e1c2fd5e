"""Tuning jobs and their episodes in SQLite, beside the dashboard's run history.

Two tables in the run database (``runs.sqlite3`` of ``PEEKPASS_DATA_DIR`` when
the dashboard runs a job; a file under ``--out`` for ``peekpass tune``):
``tuning_jobs`` (one row per job: its spec, status, progress) and
``tuning_episodes`` (one row per finished episode of a job, keyed by the
episode's content hash, ``EpisodeConfig.key``). An episode finished for one
job is found again by any later job that needs the same config, as sweeps
reuse their episode files. Every write commits at once, so whatever finished
survives a crash; a job whose owning process is gone is marked
``interrupted`` and can be resumed.

Reference: A. Sharma and J. P. How, "Look Before You Leap" (the risk
parameters being tuned).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import EpisodeOutcome
from experiments.tuning.grid import TuningSpec

#: statuses of a job; ``running`` is the only unfinished one
JOB_STATUSES = ("running", "succeeded", "cancelled", "interrupted", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS tuning_jobs (
    id          TEXT PRIMARY KEY,
    status      TEXT NOT NULL,
    spec        TEXT NOT NULL,
    total       INTEGER NOT NULL,
    done        INTEGER NOT NULL,
    failed      INTEGER NOT NULL,
    created_s   REAL NOT NULL,
    started_s   REAL,
    finished_s  REAL,
    error       TEXT NOT NULL,
    owner       TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS tuning_episodes (
    job_id      TEXT NOT NULL,
    key         TEXT NOT NULL,
    setting     TEXT NOT NULL,
    outcome     TEXT NOT NULL,
    finished_s  REAL NOT NULL,
    PRIMARY KEY (job_id, key)
);
CREATE INDEX IF NOT EXISTS tuning_episodes_by_key ON tuning_episodes (key);
"""


@dataclass(frozen=True)
class JobRecord:
    """One stored tuning job.

    Attributes:
        job_id: unique id.
        status: one of ``JOB_STATUSES``.
        spec: what it runs.
        total: episodes in the job.
        done: episodes finished (including failed ones).
        failed: episodes whose run raised (kept out of the results).
        created_s, started_s, finished_s: epoch times [s] (started_s: the latest start or resume).
        error: why it failed or was interrupted (empty otherwise).
    """

    job_id: str
    status: str
    spec: TuningSpec
    total: int
    done: int
    failed: int
    created_s: float
    started_s: float | None
    finished_s: float | None
    error: str

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> JobRecord:
        return cls(job_id=row["id"], status=row["status"], spec=TuningSpec.model_validate_json(row["spec"]),
                   total=row["total"], done=row["done"], failed=row["failed"], created_s=row["created_s"],
                   started_s=row["started_s"], finished_s=row["finished_s"], error=row["error"])


class TuningStore:
    """The tuning tables of one SQLite file (thread-safe: one connection per call).

    Args:
        path: the database file (its folder is created when missing).
        owner: names the process that runs jobs (``host:pid:start``), for ``interrupt_orphans``.
    """

    def __init__(self, path: Path, owner: str = "") -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.owner = owner
        self._lock = threading.Lock()
        with self._connect() as conn:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.executescript(_SCHEMA)

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        conn = sqlite3.connect(self.path, timeout=5.0)
        conn.row_factory = sqlite3.Row
        try:
            with conn:  # commits, or rolls back on an exception
                yield conn
        finally:
            conn.close()

    # -- jobs ---------------------------------------------------------------------
    def create_job(self, spec: TuningSpec) -> JobRecord:
        """A new job in status ``running`` (its owner: this store's)."""
        job_id = uuid.uuid4().hex[:12]
        now = time.time()
        with self._connect() as conn:
            conn.execute(
                "INSERT INTO tuning_jobs VALUES (?, 'running', ?, ?, 0, 0, ?, ?, NULL, '', ?)",
                (job_id, spec.model_dump_json(), spec.episode_count, now, now, self.owner),
            )
        job = self.get_job(job_id)
        assert job is not None
        return job

    def get_job(self, job_id: str) -> JobRecord | None:
        with self._connect() as conn:
            row = conn.execute("SELECT * FROM tuning_jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else JobRecord.from_row(row)

    def list_jobs(self, limit: int = 50) -> list[JobRecord]:
        """Newest first."""
        with self._connect() as conn:
            rows = conn.execute("SELECT * FROM tuning_jobs ORDER BY created_s DESC, rowid DESC LIMIT ?",
                                (limit,)).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    def resume_job(self, job_id: str) -> JobRecord | None:
        """Mark an unfinished (interrupted or cancelled) job running again, owned by this store; None if absent."""
        with self._connect() as conn:
            conn.execute("UPDATE tuning_jobs SET status = 'running', started_s = ?, finished_s = NULL, error = '', "
                         "owner = ? WHERE id = ?", (time.time(), self.owner, job_id))
        return self.get_job(job_id)

    def finish_job(self, job_id: str, status: str, error: str = "") -> None:
        """Set a final status (only a running job changes)."""
        if status not in JOB_STATUSES or status == "running":
            raise ValueError(f"final status must be one of {JOB_STATUSES[1:]}, got {status!r}")
        with self._connect() as conn:
            conn.execute("UPDATE tuning_jobs SET status = ?, finished_s = ?, error = ? "
                         "WHERE id = ? AND status = 'running'", (status, time.time(), error, job_id))

    def interrupt_orphans(self, alive: Callable[[str], bool]) -> list[str]:
        """Mark running jobs whose owner is neither this store's nor ``alive`` as interrupted; their ids."""
        with self._connect() as conn:
            rows = conn.execute("SELECT id, owner FROM tuning_jobs WHERE status = 'running'").fetchall()
            ids = [r["id"] for r in rows if r["owner"] != self.owner and not alive(r["owner"])]
            for job_id in ids:
                conn.execute("UPDATE tuning_jobs SET status = 'interrupted', finished_s = ?, error = ? WHERE id = ?",
                             (time.time(), "the process running the job stopped (restart, crash or kill)", job_id))
        return ids

    # -- episodes -----------------------------------------------------------------
    def add_episode(self, job_id: str, setting: dict[str, float], outcome: EpisodeOutcome) -> None:
        """Store one finished episode of a job and count it (a failed run counts in ``failed`` only)."""
        with self._lock, self._connect() as conn:
            if outcome.ok:
                cur = conn.execute(
                    "INSERT OR IGNORE INTO tuning_episodes VALUES (?, ?, ?, ?, ?)",
                    (job_id, outcome.config.key, json.dumps(setting, sort_keys=True),
                     json.dumps(outcome.to_json(), allow_nan=False), time.time()),
                )
                if cur.rowcount:
                    conn.execute("UPDATE tuning_jobs SET done = done + 1 WHERE id = ?", (job_id,))
            else:
                conn.execute("UPDATE tuning_jobs SET failed = failed + 1 WHERE id = ?", (job_id,))

    def episodes(self, job_id: str) -> list[tuple[dict[str, float], EpisodeOutcome]]:
        """The job's finished episodes, in the order they finished."""
        with self._connect() as conn:
            rows = conn.execute("SELECT setting, outcome FROM tuning_episodes WHERE job_id = ? "
                                "ORDER BY finished_s, rowid", (job_id,)).fetchall()
        return [(json.loads(r["setting"]), EpisodeOutcome.from_json(json.loads(r["outcome"]))) for r in rows]

    def find_episode(self, config: EpisodeConfig) -> EpisodeOutcome | None:
        """A finished episode of the same config from any job (the same content hash), or None."""
        with self._connect() as conn:
            row = conn.execute("SELECT outcome FROM tuning_episodes WHERE key = ? LIMIT 1", (config.key,)).fetchone()
        if row is None:
            return None
        outcome = EpisodeOutcome.from_json(json.loads(row["outcome"]))
        return outcome if outcome.config == config else None

    def reset_failed(self, job_id: str) -> None:
        """Forget the failed count before a resume (failed episodes run again)."""
        with self._connect() as conn:
            conn.execute("UPDATE tuning_jobs SET failed = 0 WHERE id = ?", (job_id,))
