"""Episodes of a tuning job recorded on demand, for the workbench's "open episode".

A tuning job (``experiments.tuning``) stores each episode's config and
outcome, not a recording. Episodes are deterministic under their config, so
``TuningRecordings.record`` runs the chosen one again with the episode
recorder (``experiments.recorded.rerun_recorded``) to
``<data_dir>/recordings/tuning-<episode key>.mcap``, where the live server's
replay page already finds recordings by id (``mount_replays``). The re-run
happens in a spawned child process at the tuning workers' low priority
(``PEEKPASS_TUNING_NICE``), never in the server process, so the control
loop keeps its tick time; it is killed after ``timeout_s``. One re-run at a
time; a file already there (a complete one) is reused, not re-run. The file
is written under a temporary name and renamed when whole, and the folder is
then cut to ``PEEKPASS_RECORDINGS_MAX_MB`` like the missions' files.

Reference: A. Sharma and J. P. How, "Look Before You Leap" (the planner whose
risk parameters the job tunes).
"""

from __future__ import annotations

import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.web.recordings import enforce_cap
from experiments.sweeps.runner import EpisodeOutcome
from recording.reader import is_complete, read_recording

#: recording ids of tuning episodes: this prefix and the episode's content hash
ID_PREFIX = "tuning-"
#: wall-clock bound of one re-run, child start included [s]
DEFAULT_TIMEOUT_S = 300.0
#: record requests running or waiting at once; more are refused at once (each waiting one holds
#: a thread of the web server's pool, which every other synchronous route needs too)
MAX_REQUESTS = 4


class RecordTimeout(TimeoutError):
    """The re-run did not finish within the time bound (its process was killed)."""


class RecordBusy(RuntimeError):
    """``MAX_REQUESTS`` record requests are already running or waiting for the re-run slot."""


class RecordFailed(RuntimeError):
    """The re-run raised or its process died."""


@dataclass(frozen=True)
class EpisodeRecording:
    """A tuning episode's recording.

    Attributes:
        rec_id: the id the replay page opens (``/static/replay.html?rec=<rec_id>``).
        path: the file.
        ticks: control ticks in the file.
        outcome: the re-run's outcome (the stored one when the file was reused).
        note: empty when the re-run's ticks and outcome equal the stored episode's, else what differs.
        reused: the file was there already; nothing ran.
    """

    rec_id: str
    path: Path
    ticks: int
    outcome: str
    note: str
    reused: bool


def _reusable_ticks(path: Path) -> int | None:
    """The ticks of a complete, undamaged recording at ``path``; None when it must be recorded again."""
    if not (path.is_file() and is_complete(path)):
        return None
    try:
        rec = read_recording(path)
    except (OSError, ValueError):  # not MCAP, or past the read limits
        return None
    return None if rec.truncated or rec.problems or rec.data_crc_mismatch else rec.ticks


def recording_id(outcome: EpisodeOutcome) -> str:
    return f"{ID_PREFIX}{outcome.config.key}"


def _worker(nice: int, config: dict[str, Any], stored: dict[str, Any], path: str, results: Any) -> None:
    """Child process: re-run the episode recorded to ``path`` and put its ticks, outcome and note."""
    if nice > 0:
        os.nice(nice)
    try:
        import torch

        torch.set_num_threads(1)
        # start-up cost: the child imports the episode stack after torch.set_num_threads(1)
        from app.settings import Settings
        from experiments.recorded import reproduction_note, rerun_recorded  # the same start-up cost
        from experiments.sweeps.config import EpisodeConfig  # the same start-up cost

        metrics = rerun_recorded(EpisodeConfig.from_dict(config), Path(path), Settings(viser=False, store=False))
        results.put({"ticks": int(metrics.get("ticks", 0)), "outcome": str(metrics.get("outcome", "")),
                     "note": reproduction_note(metrics, stored)})
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which answers with it
        results.put({"error": f"{type(exc).__name__}: {exc}"})


class TuningRecordings:
    """Re-runs tuning episodes recorded, one at a time, into one folder.

    Args:
        folder: the server's recordings folder.
        max_bytes: the folder's size cap (``PEEKPASS_RECORDINGS_MAX_MB``).
        nice: niceness of the re-run's process.
        timeout_s: wall-clock bound of one re-run.
    """

    def __init__(self, folder: Path, max_bytes: float, nice: int = 10,
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.folder = Path(folder)
        self.max_bytes = max_bytes
        self.nice = nice
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._requests = threading.BoundedSemaphore(MAX_REQUESTS)
        #: re-runs started (a reused file starts none)
        self.runs = 0

    def record(self, outcome: EpisodeOutcome) -> EpisodeRecording:
        """The episode's recording: the file there, or a re-run now.

        Raises:
            RecordBusy: ``MAX_REQUESTS`` requests are running or waiting already (nothing waits).
            RecordTimeout: no re-run slot, or the re-run, within ``timeout_s``.
            RecordFailed: the re-run raised or its process died.
        """
        if not self._requests.acquire(blocking=False):
            raise RecordBusy(f"{MAX_REQUESTS} episode recordings are running or waiting; try again later")
        try:
            return self._record(outcome)
        finally:
            self._requests.release()

    def _record(self, outcome: EpisodeOutcome) -> EpisodeRecording:
        rec_id = recording_id(outcome)
        path = self.folder / f"{rec_id}.mcap"
        deadline = time.monotonic() + self.timeout_s
        if not self._lock.acquire(timeout=self.timeout_s):
            raise RecordTimeout(f"another episode is being recorded; none free within {self.timeout_s:.0f} s")
        try:
            ticks = _reusable_ticks(path)
            if ticks is not None:
                stored = str(outcome.metrics.get("outcome", ""))
                return EpisodeRecording(rec_id, path, ticks, stored, "", reused=True)
            result = self._rerun(outcome, path, deadline)
        finally:
            self._lock.release()
        return EpisodeRecording(rec_id, path, result["ticks"], result["outcome"], result["note"], reused=False)

    def _rerun(self, outcome: EpisodeOutcome, path: Path, deadline: float) -> dict[str, Any]:
        import multiprocessing

        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")  # neither a recording id nor a *.mcap the cap counts
        ctx = multiprocessing.get_context("spawn")
        results = ctx.Queue()
        proc = ctx.Process(target=_worker, name="peekpass-tuning-record", daemon=True,
                           args=(self.nice, outcome.config.to_dict(), outcome.metrics, str(tmp), results))
        self.runs += 1
        proc.start()
        try:
            result = self._wait(proc, results, deadline)
            if "error" in result:
                raise RecordFailed(result["error"])
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        finally:
            if proc.is_alive():
                proc.terminate()
            proc.join(timeout=5.0)
            results.cancel_join_thread()
        os.replace(tmp, path)
        enforce_cap(self.folder, self.max_bytes, keep=path)
        return result

    def _wait(self, proc: Any, results: Any, deadline: float) -> dict[str, Any]:
        ended: dict[str, Any] | None = None
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise RecordTimeout(f"the episode's re-run took over {self.timeout_s:.0f} s")
            try:
                got: dict[str, Any] = results.get(timeout=min(0.5, left))
                return got
            except queue.Empty:
                if ended is not None:
                    return ended
                if proc.exitcode is not None:  # its result may still be in the pipe: one more look
                    ended = {"error": f"the recording process ended with exit code {proc.exitcode}"}
