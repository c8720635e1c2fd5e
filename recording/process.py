"""The server's recorder in a child process, so recording never takes the loop's GIL.

Converting one tick to Foxglove messages is about 10 ms of Python (protobuf
objects for every drawn point, JSON for the observation); in the server's
process that time would hold the GIL the control loop and the web server
need (the same reason the planner runs in a child, ``app.runtime.planner_process``).
``RecorderProcess`` runs a ``Recorder`` in a spawned child; the loop only
puts the tick's immutable snapshot on a bounded ``multiprocessing`` queue
(``put_nowait``: a full queue drops the tick and counts it; the pickling
happens in the queue's feeder thread, about 0.3 ms a tick, mostly memcpy).
The child runs at a lower priority (``CHILD_NICENESS``), so on a machine
short of cores the control loop's process is scheduled first.

File changes travel with the ticks (the route of each tick), so a file
always holds exactly the ticks routed to it, in order. The Foxglove live
server runs in the child too, as a sink of the same context.

If the server dies without closing it (SIGKILL), the child notices its
parent is gone within ``PARENT_POLL_S``, writes what it has and closes the
file properly; if both die (a power cut, the process group killed), the file
ends at its last flushed chunk and reads as truncated.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue
import signal
import uuid
from typing import TYPE_CHECKING, Any

from recording.recorder import FLUSH_PERIOD_S, KEEP, QUEUE_SIZE, FileSpec, Recorder, Route

if TYPE_CHECKING:
    from recording.snapshot import Snapshot
    from recording.stream_settings import StreamSettings

log = logging.getLogger(__name__)

#: how often the child checks that its parent still runs [s]
PARENT_POLL_S = 0.5
#: how long the child may take to start (imports) before a reply is given up on [s]
START_TIMEOUT_S = 60.0
#: scheduling niceness the child adds: on a busy machine the control loop's process
#: gets the CPU first; the recorder catches up from its queue (or drops, counted)
CHILD_NICENESS = 10


def _child(settings: StreamSettings, flush_period_s: float, inbox: Any, replies: Any, parent_pid: int,
           on_closed: Any) -> None:
    """Child process: forward the inbox to a ``Recorder`` until told to stop or orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when recording ends
    try:
        os.nice(CHILD_NICENESS)
    except OSError:
        pass
    recorder = Recorder(settings, flush_period_s=flush_period_s, on_closed=on_closed)
    server = None
    try:
        while True:
            try:
                item = inbox.get(timeout=PARENT_POLL_S)
            except queue.Empty:
                if os.getppid() != parent_pid:
                    return  # orphaned: finally closes the file
                continue
            if item is None:
                return
            kind, payload = item
            if kind == "tick":
                recorder.submit(payload[0], payload[1], block=True)
            elif kind == "op":
                recorder._put(("op", payload), block=True)
            elif kind == "barrier":
                recorder.flush()
                replies.put(("barrier", payload))
            elif kind == "live":
                try:
                    import foxglove

                    server = foxglove.start_server(name="peekpass", host=payload[0], port=payload[1],
                                                   context=recorder.context)
                    recorder.live = True
                    replies.put(("live", int(server.port)))
                except Exception as exc:  # noqa: BLE001 - reported to the parent
                    replies.put(("live", f"{type(exc).__name__}: {exc}"))
    finally:
        recorder.close()
        if server is not None:
            server.stop()


class RecorderProcess:
    """A ``Recorder`` in a child process, with the calls the server needs.

    The child starts with the first tick routed to a file, or with the live
    server: a server that records nothing never starts one.

    Args:
        settings: app settings (the scene's decimation counts).
        flush_period_s: longest time between chunk flushes in the child [s].
        queue_size: ticks waiting before new ones are dropped.
        on_closed: picklable callable run in the child with each closed file's spec
            (the size cap); None: nothing.
    """

    def __init__(self, settings: StreamSettings, *, flush_period_s: float = FLUSH_PERIOD_S,
                 queue_size: int = QUEUE_SIZE, on_closed: Any = None) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._inbox: Any = ctx.Queue(maxsize=queue_size)
        self._replies: Any = ctx.Queue()
        self._proc = ctx.Process(target=_child, name="peekpass-recorder", daemon=True,
                                 args=(settings, flush_period_s, self._inbox, self._replies,
                                       os.getpid(), on_closed))
        self._started = False
        self.dropped = 0
        self.ticks_written = 0  # ticks handed to the child for a file or the live server
        self.live = False
        self.current: FileSpec | None = None

    @property
    def pid(self) -> int | None:
        """The child's pid (None before it started)."""
        return self._proc.pid

    def _start(self) -> None:
        if not self._started:
            self._started = True
            self._proc.start()

    def submit(self, snapshot: Snapshot, route: Route = KEEP) -> bool:
        """Queue one tick for ``route`` (returns at once). False: dropped, the queue is full."""
        if not self._started:
            if route is None or route == KEEP:
                return True  # nothing is recorded and nothing listens
            self._start()
        try:
            self._inbox.put_nowait(("tick", (snapshot, route)))
        except queue.Full:
            self.dropped += 1
            return False
        if route != KEEP:
            self.current = route  # type: ignore[assignment]
        if self.current is not None or self.live:
            self.ticks_written += 1
        return True

    def operator(self, kind: str, data: dict[str, Any]) -> bool:
        """Queue one operator command. False: dropped."""
        import time

        try:
            self._inbox.put_nowait(("op", (time.time(), {"kind": kind, **data})))
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _ask(self, kind: str, payload: Any, timeout_s: float) -> Any:
        self._start()
        self._inbox.put((kind, payload), timeout=timeout_s)
        while True:
            got_kind, value = self._replies.get(timeout=timeout_s)
            if got_kind == kind and (kind != "barrier" or value == payload):
                return value

    def flush(self, timeout_s: float = 10.0) -> bool:
        """Wait until every tick queued so far is written and flushed to disk."""
        if not self._started:
            return True
        token = uuid.uuid4().hex
        try:
            return bool(self._ask("barrier", token, timeout_s) == token)
        except (queue.Empty, queue.Full):
            return False

    def start_live(self, host: str, port: int) -> int:
        """Start the Foxglove WebSocket server in the child; returns its port.

        Raises: RuntimeError when it cannot start (the child's error in the message).
        """
        try:
            answer = self._ask("live", (host, port), START_TIMEOUT_S)
        except (queue.Empty, queue.Full):
            raise RuntimeError("the recorder process did not answer") from None
        if not isinstance(answer, int):
            raise RuntimeError(str(answer))
        self.live = True
        return answer

    def close(self, timeout_s: float = 15.0) -> None:
        """Write what is queued, close the open file and the live server, end the child."""
        if not self._started:
            self._inbox.close()
            self._replies.close()
            return
        try:
            self._inbox.put(None, timeout=timeout_s)
        except queue.Full:
            pass
        self._proc.join(timeout_s)
        if self._proc.is_alive():
            log.error("recorder process did not stop; terminating it (its file reads as truncated)")
            self._proc.terminate()
            self._proc.join(5.0)
        self._inbox.close()
        self._replies.close()
