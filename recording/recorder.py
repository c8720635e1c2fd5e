"""The recording writer: a bounded queue and one thread that owns the Foxglove context.

The control loop of the peek-and-pass planner (Sharma & How, "Look Before You
Leap") only puts references on the queue (``put_nowait``; a full queue drops
the item and counts it, never blocks): converting a snapshot to messages,
compressing and writing all happen in the writer thread.

Durability: the MCAP writer closes its chunk and flushes the file at least
every ``flush_period_s`` (``MCAPWriter.flush``), so a process killed with
SIGKILL loses at most about that much; the file then has no summary or
footer, and ``recording.reader`` reads it up to the last whole chunk and
reports it truncated.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Literal

import foxglove
from foxglove.mcap import MCAPWriteOptions

from recording import channels as topics
from recording.channels import Channels
from recording.convert import TickConverter, log_time_ns

if TYPE_CHECKING:
    from recording.snapshot import Snapshot
    from recording.stream_settings import StreamSettings

log = logging.getLogger(__name__)

#: items kept waiting before new ones are dropped [items]
QUEUE_SIZE = 512
#: longest time between chunk flushes [s] (what a SIGKILL may lose)
FLUSH_PERIOD_S = 0.5
#: MCAP metadata record name
METADATA_NAME = "peekpass"
#: operator commands kept while no file is open, written first into the next one
#: (the command that starts a mission comes before its file) [commands, s]
PENDING_OPS = 32
PENDING_OPS_MAX_AGE_S = 10.0


@dataclass(frozen=True)
class FileSpec:
    """Where a recording goes and what it says about itself.

    Attributes:
        key: identifies the file (a run id); a new key closes the old file and opens this one.
        path: the ``.mcap`` file.
        metadata: file metadata (string values).
    """

    key: str
    path: Path
    metadata: dict[str, str] = field(default_factory=dict)


#: the file a tick goes to: a spec (opened when it is not the open one), None (close the
#: open file, record nothing) or ``KEEP`` (the open file, whatever it is)
KEEP: Final = "keep"
Route = FileSpec | None | Literal["keep"]


class Recorder:
    """Writes snapshots and operator events to MCAP files (and a live Foxglove server).

    Args:
        settings: app settings (the stream decimation counts are reused for the scene).
        on_closed: called with each closed file's spec (retention), in the writer thread.
        flush_period_s: longest time between chunk flushes [s].
        queue_size: pending items before new ones are dropped.
    """

    def __init__(
        self,
        settings: StreamSettings,
        *,
        on_closed: Callable[[FileSpec], None] | None = None,
        flush_period_s: float = FLUSH_PERIOD_S,
        queue_size: int = QUEUE_SIZE,
    ) -> None:
        self.context = foxglove.Context()
        self.channels = Channels(self.context)
        self._converter = TickConverter(self.channels, settings)
        self._on_closed = on_closed
        self.flush_period_s = flush_period_s
        self.dropped = 0
        self.write_errors = 0
        self.ticks_written = 0
        self.live = False  # a Foxglove WebSocket server is a sink of this context
        self._file: FileSpec | None = None
        self._writer: Any = None
        self._last_flush = time.monotonic()
        self._pending_ops: deque[tuple[float, bytes]] = deque(maxlen=PENDING_OPS)
        self._queue: queue.Queue[tuple[str, Any] | None] = queue.Queue(maxsize=queue_size)
        self._thread = threading.Thread(target=self._loop, name="peekpass-recorder", daemon=True)
        self._thread.start()

    # -- any thread ----------------------------------------------------------------
    def _put(self, item: tuple[str, Any] | None, block: bool = False) -> bool:
        try:
            self._queue.put(item, block=block)
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def submit(self, snapshot: Snapshot, route: Route = KEEP, block: bool = False) -> bool:
        """Queue one tick for the file ``route`` names. False: dropped (queue full, ``block`` off).

        With ``block`` off it returns at once (a snapshot subscriber of the control loop).
        """
        return self._put(("tick", (snapshot, route)), block)

    def operator(self, kind: str, data: dict[str, Any]) -> bool:
        """Queue one operator command (teleop, estop, mission, params, ...). False: dropped."""
        return self._put(("op", (time.time(), {"kind": kind, **data})))

    def open(self, spec: FileSpec) -> None:
        """Start a new file (closing the open one) before the next queued tick."""
        self._queue.put(("open", spec))

    def close_file(self) -> None:
        self._queue.put(("close", None))

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until everything queued so far is written and flushed to disk."""
        done = threading.Event()
        self._queue.put(("barrier", done))
        return done.wait(timeout_s)

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, close the open file (summary and footer), stop the thread."""
        self._queue.put(None)
        self._thread.join(timeout_s)

    @property
    def current(self) -> FileSpec | None:
        return self._file

    # -- the writer thread ---------------------------------------------------------------
    def _loop(self) -> None:
        while True:
            wait = max(0.0, self._last_flush + self.flush_period_s - time.monotonic())
            try:
                item = self._queue.get(timeout=wait if self._writer is not None else None)
            except queue.Empty:
                item = ("flush", None)
            if item is None:
                self._close_file()
                return
            try:
                self._handle(*item)
            except Exception:  # noqa: BLE001 - a bad tick must not stop the recording
                self.write_errors += 1
                log.exception("recording %s failed", item[0])
            if self._writer is not None and time.monotonic() - self._last_flush >= self.flush_period_s:
                self._flush()

    def _handle(self, kind: str, payload: Any) -> None:
        if kind == "tick":
            snap, route = payload
            if route is None:
                self._close_file()
            elif route != KEEP and (self._file is None or route.key != self._file.key):
                self._open_file(route)
            if self._writer is not None or self.live:
                self._converter.log(snap)
                self.ticks_written += 1
        elif kind == "op":
            wall_s, data = payload
            message = json.dumps(data, default=str).encode()
            if self._writer is None and not self.live:
                self._pending_ops.append((wall_s, message))
            else:
                self.channels.log_json(topics.OPERATOR.name, message, log_time_ns(wall_s))
        elif kind == "open":
            self._open_file(payload)
        elif kind == "close":
            self._close_file()
        elif kind == "barrier":
            if self._writer is not None:
                self._flush()
            payload.set()

    def _open_file(self, spec: FileSpec) -> None:
        self._close_file()
        spec.path.parent.mkdir(parents=True, exist_ok=True)
        options = MCAPWriteOptions(chunk_size=None, compression_threads=0)
        self._writer = foxglove.open_mcap(spec.path, allow_overwrite=True, context=self.context,
                                          writer_options=options)
        self._writer.write_metadata(METADATA_NAME, {k: str(v) for k, v in spec.metadata.items()})
        self._file = spec
        self._converter.restart()
        now = time.time()
        for wall_s, message in self._pending_ops:
            if now - wall_s <= PENDING_OPS_MAX_AGE_S:
                self.channels.log_json(topics.OPERATOR.name, message, log_time_ns(wall_s))
        self._pending_ops.clear()
        self._flush()

    def _flush(self) -> None:
        self._last_flush = time.monotonic()
        try:
            self._writer.flush()
        except Exception:  # noqa: BLE001 - keep recording; the next flush may work
            self.write_errors += 1
            log.exception("recording flush failed")

    def _close_file(self) -> None:
        if self._writer is None:
            return
        writer, spec = self._writer, self._file
        self._writer, self._file = None, None
        try:
            writer.close()
        except Exception:  # noqa: BLE001
            self.write_errors += 1
            log.exception("closing recording %s failed", spec)
        if self._on_closed is not None and spec is not None:
            try:
                self._on_closed(spec)
            except Exception:  # noqa: BLE001
                log.exception("after closing recording %s", spec.path)
