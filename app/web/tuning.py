"""The dashboard's tuning jobs: one background job at a time beside the live control loop.

A job (``experiments.tuning``) sweeps risk parameters of the peek-and-pass
planner of Sharma & How ("Look Before You Leap") over simulated episodes and
gives the speed-safety Pareto front. ``TuningManager`` owns the one job
thread: it starts a job (a second while one runs is refused with the running
job's id), cancels it, resumes an interrupted one and reports progress and
ETA. Episodes run in a low-priority worker process by default
(``PEEKPASS_TUNING_NICE``), or on the Dask cluster of
``PEEKPASS_TUNING_CLUSTER`` (the address ``peekpass sweep --cluster`` takes),
never in the server process, so the control loop keeps its tick time. Jobs
and results live in the run database (``app.runtime.store``); a server that stops
with a job under way marks it ``interrupted``, and so does the next server
for a job whose server was killed.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from app.runtime.store import owner_alive, process_owner
from app.web.recordings import recordings_dir
from app.web.tuning_recordings import TuningRecordings
from experiments.tuning.engine import Progress, StopSignal, TuningEngine
from experiments.tuning.grid import TuningSpec
from experiments.tuning.store import JobRecord, TuningStore

if TYPE_CHECKING:
    from app.settings import Settings

log = logging.getLogger(__name__)

#: how long closing waits for the job thread to stop [s]
CLOSE_TIMEOUT_S = 10.0


class JobRunning(RuntimeError):
    """Another job is running; ``job_id`` names it."""

    def __init__(self, job_id: str) -> None:
        super().__init__(f"tuning job {job_id} is running; cancel it first (DELETE /api/tuning/{job_id})")
        self.job_id = job_id


class NotResumable(RuntimeError):
    """The job finished (or is running) and cannot be resumed."""


class TuningManager:
    """Starts, cancels and watches tuning jobs; at most one runs at a time.

    Args:
        store: the tuning tables of the run database.
        engine: runs a job's episodes.
        recordings: re-runs a job's episode recorded on demand ("open episode"); None: not offered.
    """

    def __init__(self, store: TuningStore, engine: TuningEngine,
                 recordings: TuningRecordings | None = None) -> None:
        self.store = store
        self.engine = engine
        self.recordings = recordings
        self._lock = threading.Lock()
        self._job_id: str | None = None
        self._stop: StopSignal | None = None
        self._thread: threading.Thread | None = None
        self._progress: Progress | None = None
        interrupted = store.interrupt_orphans(owner_alive)
        if interrupted:
            log.warning("%d tuning job(s) of a stopped server marked interrupted: %s", len(interrupted),
                        ", ".join(interrupted))

    @property
    def running_id(self) -> str | None:
        """The id of the job under way, or None."""
        with self._lock:
            return self._job_id

    def progress(self, job_id: str) -> Progress | None:
        """Progress of the job under way (None for any other job)."""
        with self._lock:
            return self._progress if job_id == self._job_id else None

    def start(self, spec: TuningSpec) -> JobRecord:
        """Store a new job and start it.

        Raises: JobRunning naming the job under way.
        """
        with self._lock:
            self._refuse_if_running()
            job = self.store.create_job(spec)
            self._launch(job.job_id)
        return job

    def resume(self, job_id: str) -> JobRecord:
        """Continue an interrupted or cancelled job with the episodes it lacks.

        Raises: KeyError (no such job), JobRunning, NotResumable (it finished).
        """
        with self._lock:
            self._refuse_if_running()
            job = self.store.get_job(job_id)
            if job is None:
                raise KeyError(job_id)
            if job.status not in ("interrupted", "cancelled", "failed"):
                raise NotResumable(f"tuning job {job_id} is {job.status}; only an interrupted, cancelled or "
                                   f"failed job resumes")
            resumed = self.store.resume_job(job_id)
            assert resumed is not None
            self._launch(job_id)
        return resumed

    def cancel(self, job_id: str) -> bool:
        """Ask the job under way to stop (it ends ``cancelled``); False when ``job_id`` is not running."""
        with self._lock:
            if job_id != self._job_id or self._stop is None:
                return False
            self._stop.request("cancelled")
            thread = self._thread
        if thread is not None:
            thread.join(CLOSE_TIMEOUT_S)
        return True

    def close(self) -> None:
        """Stop the job under way (it ends ``interrupted``, resumable) and wait for its thread."""
        with self._lock:
            stop, thread = self._stop, self._thread
        if stop is not None:
            stop.request("interrupted")
        if thread is not None:
            thread.join(CLOSE_TIMEOUT_S)

    # -- the job thread -----------------------------------------------------------
    def _refuse_if_running(self) -> None:
        if self._job_id is not None:
            raise JobRunning(self._job_id)

    def _launch(self, job_id: str) -> None:
        self._job_id, self._stop, self._progress = job_id, StopSignal(), None
        self._thread = threading.Thread(target=self._run, args=(job_id, self._stop), name="peekpass-tuning",
                                        daemon=True)
        self._thread.start()

    def _on_progress(self, progress: Progress) -> None:
        with self._lock:
            self._progress = progress

    def _run(self, job_id: str, stop: StopSignal) -> None:
        try:
            job = self.engine.run(job_id, stop=stop, on_progress=self._on_progress)
            log.info("tuning job %s %s: %d/%d episodes", job_id, job.status, job.done, job.total)
        except Exception:  # noqa: BLE001 - the thread must free the slot whatever happened
            log.exception("tuning job %s crashed", job_id)
            self.store.finish_job(job_id, "failed", "the job thread crashed (see the server log)")
        finally:
            with self._lock:
                self._job_id, self._stop, self._thread = None, None, None


def open_tuning(settings: Settings, db_path: Path | None) -> TuningManager | None:
    """The tuning manager on the run database ``db_path`` (None when history is off or it cannot open)."""
    if db_path is None:
        return None
    try:
        store = TuningStore(db_path, owner=process_owner())
    except Exception:  # noqa: BLE001 - the dashboard works without the workbench
        log.exception("tuning jobs unavailable: cannot open %s", db_path)
        return None
    engine = TuningEngine(store, workers=settings.tuning_workers, cluster=settings.tuning_cluster,
                          nice=settings.tuning_nice)
    recordings = TuningRecordings(recordings_dir(settings), settings.recordings_max_mb * 1e6,
                                  nice=settings.tuning_nice)
    return TuningManager(store, engine, recordings)
