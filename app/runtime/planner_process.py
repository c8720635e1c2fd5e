"""Run a registered planner in a child process, behind the same ``Planner`` interface.

The risk-aware peek-and-pass planner of Sharma & How ("Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways")
spends tens of milliseconds of Python per tick. In the server's process that
time holds the GIL the web server needs, so REST answers and stream frames
wait behind it. ``ProcessPlanner`` moves ``plan()`` into a child process: the
control loop sends the observation over a pipe and blocks on the answer
without holding the GIL.

Parameters are validated once, by the caller (``Runtime.update_params``), and
handed down as the planner's own model: ``TunableProcessPlanner.set_params``
gives it to a local instance of the same planner (which builds a newly chosen
predictor, so a predictor that cannot load is refused at once) and is what
``params`` shows; the model and resets travel with the next observation, and
the child only deserialises it. If the child dies or does not answer within ``timeout_s``, the
tick returns a stop with the reason and the child is restarted.
"""

from __future__ import annotations

import gc
import logging
import multiprocessing
import multiprocessing.connection
import signal
import threading
import time
from typing import Any, Generic

from planner.registry import make_planner
from planner.state import Observation, P, Planner, PlanResult, PredictingPlanner, TunablePlanner

log = logging.getLogger(__name__)

#: how long the child may take to import and build its planner [s]
START_TIMEOUT_S = 60.0
#: after a failed start, ticks stop without retrying for this long [s]
RETRY_AFTER_S = 5.0


def _serve(conn: multiprocessing.connection.Connection, name: str) -> None:
    """Child process: build the planner, then answer one observation at a time."""
    # Ctrl-C reaches the whole process group; the parent decides when this child ends
    # (a KeyboardInterrupt here printed a traceback and made the parent restart it).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    planner = make_planner(name)
    # The modules, the planner and its compiled kernels live as long as the child: frozen out of
    # the collector's sight (as the server does, app/web/main.py), a collection that lands in a
    # tick scans only what came after: the standard bench scene's one generation-1 collection in
    # 4000 ticks took 1.6 ms with the 132k start-up objects still young, 0.05 ms frozen
    # (docs/BENCHMARKS.md). Collections are rare (about 10 per 4000 ticks): not the p95 tail.
    gc.collect()
    gc.freeze()
    conn.send("ready")
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message is None:
            return
        params, reset, obs = message
        if params is not None and isinstance(planner, TunablePlanner):
            planner.set_params(params)  # validated in the parent; unpickling rebuilt it as it was
        if reset:
            planner.reset()
        plan = planner.plan(obs)
        predictor = planner.predictor_name if isinstance(planner, PredictingPlanner) else ""
        try:
            conn.send((plan, predictor))
        except (BrokenPipeError, OSError):
            return  # the parent closed this planner (e.g. switched to another one)


def spawn_planner(name: str, timeout_s: float = 2.0) -> ProcessPlanner:
    """The registered planner ``name`` in its own process: a ``TunableProcessPlanner``
    when that planner is a ``TunablePlanner``, else a ``ProcessPlanner``.

    Raises:
        planner.registry.UnknownPlannerError: unknown name (raised at once, in the parent).
    """
    local = make_planner(name)
    if isinstance(local, TunablePlanner):
        return TunableProcessPlanner(name, timeout_s, local)
    return ProcessPlanner(name, timeout_s, local)


class ProcessPlanner:
    """A registered planner running in its own process (one without tunable parameters;
    ``spawn_planner`` picks ``TunableProcessPlanner`` for one with them).

    Args:
        name: registered planner name (``planner.registry``).
        timeout_s: longest a tick may wait for a plan before it is a fault [s].
        local: a local instance of the same planner (default: built from ``name``).

    Raises:
        planner.registry.UnknownPlannerError: unknown name (raised at once, in the parent).
    """

    def __init__(self, name: str, timeout_s: float = 2.0, local: Planner | None = None) -> None:
        self._local: Planner = make_planner(name) if local is None else local
        self.name = self._local.name
        self._registered = name
        self.timeout_s = timeout_s
        self.predictor_name = ""
        self._lock = threading.Lock()
        #: the parameter model the child takes before its next plan (None: keep its own)
        self._pending: Any = None
        self._reset = False
        self._ctx = multiprocessing.get_context("spawn")
        self._proc: Any = None
        self._conn: multiprocessing.connection.Connection | None = None
        self._retry_at = 0.0
        self._closed = False

    # -- the Planner interface -------------------------------------------------
    def _params_in_effect(self) -> Any:
        """The model a fresh child must take (None: the planner has no parameters)."""
        return None

    def reset(self) -> None:
        self._local.reset()
        with self._lock:
            self._reset = True

    def plan(self, obs: Observation) -> PlanResult:
        """One tick in the child; never raises."""
        return self._round_trip(obs, None)

    def _outgoing(self, override: Any) -> Any:
        """The parameter model to send with the next observation (None: the child keeps its own);
        ``self._lock`` held. A planner without parameters has none to send."""
        return self._pending

    def _round_trip(self, obs: Observation, override: Any) -> PlanResult:
        """One tick in the child with ``override`` (None: the parameters in effect); never raises."""
        if self._closed:
            return PlanResult.stopped("planner closed")
        if time.monotonic() < self._retry_at:
            return PlanResult.stopped("planner process failed to start; retrying soon")
        try:
            conn = self._ensure_started()
            with self._lock:
                params, reset = self._outgoing(override), self._reset
                self._pending, self._reset = None, False
            conn.send((params, reset, obs))
            if not conn.poll(self.timeout_s):
                self._restart(f"no plan within {self.timeout_s:g} s")
                return PlanResult.stopped(f"planner process timed out ({self.timeout_s:g} s)")
            plan, predictor = conn.recv()
        except (EOFError, OSError, BrokenPipeError) as exc:
            if self._closed:  # closed by its owner while this tick was planning
                return PlanResult.stopped("planner closed")
            started = self._proc is not None
            self._restart(f"{type(exc).__name__}: {exc}")
            if not started:
                self._retry_at = time.monotonic() + RETRY_AFTER_S
                return PlanResult.stopped(f"planner process failed to start: {exc}")
            return PlanResult.stopped("planner process died; restarting it")
        self.predictor_name = predictor
        result: PlanResult = plan
        return result

    # -- process lifecycle -------------------------------------------------------
    def start(self) -> None:
        """Start the child and wait until its planner is built."""
        self._ensure_started()

    def _ensure_started(self) -> multiprocessing.connection.Connection:
        conn, proc = self._conn, self._proc  # close() may run on another thread
        if conn is not None and proc is not None and proc.is_alive():
            return conn
        if self._closed:
            raise OSError("planner closed")
        self._stop_child()  # a dead child: drop its pipe before starting a fresh one
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(child, self._registered),
                                 name=f"peekpass-planner-{self._registered}", daemon=True)
        proc.start()
        child.close()
        try:
            ready = parent.poll(START_TIMEOUT_S) and parent.recv() == "ready"
        except EOFError:
            ready = False
        if not ready:
            proc.kill()
            proc.join(timeout=1.0)
            parent.close()
            raise OSError(f"planner process {self._registered!r} did not start")
        self._proc, self._conn = proc, parent
        # the fresh child starts from defaults: hand it the parameters in effect
        params = self._params_in_effect()
        with self._lock:
            if params is not None:
                self._pending = params
        return parent

    def _restart(self, why: str) -> None:
        log.warning("planner process %s restarting: %s", self._registered, why)
        self._stop_child()

    def close(self) -> None:
        """Stop the child for good: later ``plan`` calls return a stop."""
        self._closed = True
        self._stop_child()

    def _stop_child(self) -> None:
        """Stop the child (the next ``plan`` starts a new one)."""
        conn, proc = self._conn, self._proc
        self._conn, self._proc = None, None
        if conn is not None:
            try:
                conn.send(None)
            except (OSError, BrokenPipeError):
                pass
            conn.close()
        if proc is not None:
            proc.join(timeout=1.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=1.0)


class TunableProcessPlanner(ProcessPlanner, Generic[P]):
    """A registered ``TunablePlanner`` in its own process; itself a ``TunablePlanner``.

    Args:
        name: registered planner name (``planner.registry``).
        timeout_s: longest a tick may wait for a plan before it is a fault [s].
        local: a local instance of the same planner, the one ``params`` shows.
    """

    def __init__(self, name: str, timeout_s: float, local: TunablePlanner[P]) -> None:
        super().__init__(name, timeout_s, local)
        self._tunable = local
        #: the model the child plans with now (None: its own defaults, before the first send)
        self._sent: P | None = None

    @property
    def params(self) -> P:
        """The model the next ``plan`` uses."""
        return self._tunable.params

    def set_params(self, params: P) -> None:
        """Swap in ``params`` (validated by the caller): in the local instance now (which may
        refuse it, e.g. a predictor that cannot load), in the child before its next plan."""
        self._tunable.set_params(params)
        with self._lock:
            self._pending = params

    def _params_in_effect(self) -> P:
        return self._tunable.params

    def plan_with(self, obs: Observation, params: P) -> PlanResult:
        """One tick in the child with ``params`` instead of ``self.params``, which stay as they are
        (the live loop's smaller soft search, ``app.runtime.soft_search``); never raises. The child
        is sent a model only when it differs from the one it has (the next ``plan`` sends
        ``self.params`` back)."""
        return self._round_trip(obs, params)

    def _outgoing(self, override: Any) -> P | None:
        wanted = override if override is not None else self._tunable.params
        if self._pending is None and wanted is self._sent:
            return None
        self._sent = wanted
        return wanted
