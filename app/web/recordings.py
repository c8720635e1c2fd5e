"""The server's recordings: one MCAP file per mission, beside the run store, with a size cap.

While a mission is active every published snapshot of the peek-and-pass
loop (Sharma & How, "Look Before You Leap") goes to
``<data_dir>/recordings/<run id>.mcap``, the run id being the run store's
(``app.runtime.store.RunRecorder.run_id``), so ``GET /api/runs/{id}/recording``
finds it. Operator commands go to the same file. The writing happens in a
child process (``recording.process``); this module decides, on the loop
thread and cheaply, which file each tick belongs to. ``PEEKPASS_RECORD=false``
switches files off; ``PEEKPASS_FOXGLOVE_PORT`` publishes the same channels
live (``foxglove.start_server`` on an internal 127.0.0.1 port in the recorder
process, a sink of the same context as the files), behind an
``app.web.viz.gate.AccessGate`` on that port: the API's Host and Origin rules, which
the SDK's server cannot apply itself (``FOXGLOVE_ORIGINS`` are allowed there too).

Retention: after each file closes (and at start) the folder is cut to
``PEEKPASS_RECORDINGS_MAX_MB``, oldest modification time first; the file
being written is never deleted.
"""

from __future__ import annotations

import dataclasses
import logging
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.web.ids import is_stored_recording_id
from app.web.security import AccessPolicy
from app.web.viz.gate import AccessGate
from recording.metadata import file_metadata, source_commit
from recording.mission import Mission, MissionStatus
from recording.process import RecorderProcess
from recording.recorder import FileSpec

if TYPE_CHECKING:
    from app.runtime.loop import Runtime
    from app.settings import Settings
    from app.web.security import AccessPolicy
    from app.web.viz.gate import AccessGate
    from recording.snapshot import Snapshot

log = logging.getLogger(__name__)

#: the folder under the data directory
RECORDINGS_DIR = "recordings"
#: loopback only: the SDK's WebSocket server has no token check
FOXGLOVE_HOST = "127.0.0.1"
#: browser origins the Foxglove gate admits besides the API's: the Foxglove web app
FOXGLOVE_ORIGINS = frozenset({"https://app.foxglove.dev"})


def recordings_dir(settings: Settings) -> Path:
    return Path(settings.data_dir) / RECORDINGS_DIR


def recording_path(settings: Settings, run_id: str) -> Path | None:
    """The recording of a run (or a tuning episode), None when the id has neither format (``app.web.ids``)
    or no file."""
    if not is_stored_recording_id(run_id):
        return None
    path = recordings_dir(settings) / f"{run_id}.mcap"
    return path if path.is_file() else None


def enforce_cap(folder: Path, max_bytes: float, keep: Path | None = None) -> list[Path]:
    """Delete the oldest ``*.mcap`` files of ``folder`` until they fit in ``max_bytes``.

    Returns: the deleted files, oldest first.
    """
    files = []
    for path in folder.glob("*.mcap"):
        try:
            st = path.stat()
        except OSError:
            continue
        files.append((st.st_mtime, path.name, path, st.st_size))
    files.sort()
    total = sum(f[3] for f in files)
    deleted: list[Path] = []
    for _, _, path, size in files:
        if total <= max_bytes:
            break
        if keep is not None and path == keep:
            continue
        try:
            path.unlink()
        except OSError:
            log.exception("cannot delete old recording %s", path)
            continue
        total -= size
        deleted.append(path)
    if deleted:
        log.info("recordings over %.0f MB: deleted %d oldest", max_bytes / 1e6, len(deleted))
    return deleted


class FolderCap:
    """After each closed file: cut the folder to the size cap (runs in the recorder process)."""

    def __init__(self, folder: Path, max_bytes: float) -> None:
        self.folder = folder
        self.max_bytes = max_bytes

    def __call__(self, spec: FileSpec) -> None:
        enforce_cap(self.folder, self.max_bytes)


class MissionRecordings:
    """Records each active mission of a runtime to its own file.

    Args:
        settings: app settings (``record``, ``data_dir``, ``recordings_max_mb``, ``foxglove_port``).
        runtime: the runtime whose snapshots and operator commands are recorded.
        run_id: the run store's id of a mission (a per-session id when there is no store).
    """

    def __init__(self, settings: Settings, runtime: Runtime,
                 run_id: Callable[[Mission], str] | None = None) -> None:
        self.settings = settings
        self.folder = recordings_dir(settings)
        self.max_bytes = settings.recordings_max_mb * 1e6
        session = uuid.uuid4().hex[:8]
        self._run_id = run_id or (lambda m: f"{session}-{m.mission_id}")
        self._runtime = runtime
        self._spec: FileSpec | None = None
        self.deleted: list[Path] = []
        #: the access gate in front of the Foxglove live server (``start_live``)
        self.live_gate: AccessGate | None = None
        if settings.record:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.deleted += enforce_cap(self.folder, self.max_bytes)
        source_commit()  # looked up once, here, not on the loop's first mission
        self.recorder = RecorderProcess(settings, on_closed=FolderCap(self.folder, self.max_bytes))
        self._unsubscribe = runtime.subscribe(self._on_snapshot)
        runtime.operator_listeners.append(self.recorder.operator)

    def start_live(self, port: int, policy: AccessPolicy | None = None) -> int:
        """Start the Foxglove WebSocket server (in the recorder process, on a free internal port of
        127.0.0.1) behind an access gate on ``FOXGLOVE_HOST:port``; returns the gate's port.

        Args:
            port: the public port (0: a free one).
            policy: the API's access policy (default: loopback only, no token), with
                ``FOXGLOVE_ORIGINS`` added.

        Raises: RuntimeError or OSError when it cannot start.
        """

        policy = policy or AccessPolicy()
        policy = dataclasses.replace(policy, allowed_origins=policy.allowed_origins | FOXGLOVE_ORIGINS)
        internal = self.recorder.start_live(FOXGLOVE_HOST, 0)
        self.live_gate = AccessGate(policy, FOXGLOVE_HOST, port, internal,
                                    name="the Foxglove live server").start()
        return self.live_gate.port

    def _on_snapshot(self, snap: Snapshot) -> None:
        # The loop thread: a queue put; a full queue drops the tick and counts it.
        self.recorder.submit(snap, self._route(snap))

    def _route(self, snap: Snapshot) -> FileSpec | None:
        """The file of the snapshot's mission (None: no mission, or recording off)."""
        m = snap.mission
        if not self.settings.record or m is None:
            return None
        key = self._run_id(m)
        if m.status is not MissionStatus.ACTIVE:
            # the tick that ended the mission (``Runtime`` gives it that mission) is its file's last
            return self._spec if self._spec is not None and self._spec.key == key else None
        if self._spec is None or self._spec.key != key:
            self._spec = FileSpec(key, self.folder / f"{key}.mcap", file_metadata(
                scenario=snap.scenario, seed=snap.metrics.get("seed", self.settings.seed),
                planner=snap.planner, predictor=snap.predictor, params=snap.params, source="server",
                run_id=key))
        return self._spec

    def flush(self, timeout_s: float = 5.0) -> bool:
        return self.recorder.flush(timeout_s)

    def close(self) -> None:
        """Stop recording (after the loop stopped): close the open file and the live server."""
        self._unsubscribe()
        if self.live_gate is not None:
            self.live_gate.stop()
        if self.recorder.operator in self._runtime.operator_listeners:
            self._runtime.operator_listeners.remove(self.recorder.operator)
        self.recorder.close()


def open_recordings(settings: Settings, runtime: Runtime, store_recorder: Any = None,
                    policy: AccessPolicy | None = None) -> MissionRecordings | None:
    """Mission recordings of a runtime (None when neither files nor the live server are on).

    Args:
        store_recorder: the run store's ``RunRecorder`` (its run ids name the files).
        policy: the API's access policy, for the gate in front of the live server.

    A live server that cannot start is logged; the files are still recorded.
    """
    if not settings.record and settings.foxglove_port is None:
        return None
    run_id = None if store_recorder is None else store_recorder.run_id
    try:
        recordings = MissionRecordings(settings, runtime, run_id)
    except OSError:
        log.exception("recordings unavailable: cannot use %s", recordings_dir(settings))
        return None
    if settings.foxglove_port is not None:
        try:
            port = recordings.start_live(settings.foxglove_port, policy)
            log.info("Foxglove live server on ws://%s:%d", FOXGLOVE_HOST, port)
        except Exception:  # noqa: BLE001 - the dashboard works without it
            log.exception("Foxglove live server failed to start")
    return recordings
