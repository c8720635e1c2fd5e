"""The control loop: observe -> plan -> govern -> send -> advance, in its own thread.

This runs the risk-aware peek-and-pass planner of Sharma & How ("Look Before
You Leap: Socially Acceptable High-Speed Ground Robot Navigation in Crowded
Hallways") against a robot backend (simulator or CAN drive, built by
``app.runtime.backends``); missions, the demo and goal checks are the
``MissionController``'s (``app.runtime.mission_controller``). Every tick
publishes one immutable ``Snapshot``; the web layer, the stream and the viser
view only read snapshots and call the methods here, under one lock
(``Runtime.lock``) that the loop holds while it observes and while it acts on
a plan (govern, send, advance, missions), but not while the planner plans.

Failures never stop the loop: a planner exception or non-finite command
becomes a stop with the fault shown; a backend error becomes a stop and a
drive fault until the backend recovers.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any, Protocol

from app.runtime.backends import build_backend
from app.runtime.errors import Conflict, InvalidRequest, NotSupported, ParamRefused, RuntimeError_
from app.runtime.mission_controller import MissionController
from app.runtime.missions import MissionQueue
from app.runtime.planner_process import ProcessPlanner, spawn_planner
from app.runtime.soft_search import SoftSearch, SoftSearchPlanner
from app.runtime.tick_budget import DeadlineMonitor, TickBudget, calibrate_s_per_op
from app.settings import Settings
from backend import BackendError, BackendNotSupported, DriveState, DriveStatus, RobotBackend
from planner.config import PlannerParams
from planner.registry import available_planners, make_planner, uses_predictor
from planner.state import (
    Command,
    Observation,
    Planner,
    PlanResult,
    TunablePlanner,
    validated_changes,
)
from recording.frames import FrameEncoder
from recording.mission import Mission
from recording.snapshot import (
    Degraded,
    Snapshot,
    Subscriber,
    plain_metrics,
    planner_params,
    predictor_name,
)
from safety import (
    Decision,
    Held,
    Mode,
    SafetyGovernor,
    SafetyLimits,
    admitted,
    held_by,
    hidden_speed_bound,
)
from safety import (
    warm_up as warm_up_governor,
)

log = logging.getLogger(__name__)

#: the governor's limits, each read from the setting of its name
_SAFETY_LIMITS = {f.name for f in fields(SafetyLimits)}

__all__ = [
    "Conflict", "InvalidRequest", "MissionRecorder", "NotSupported", "Runtime", "RuntimeError_",
    "build_backend",
]


class MissionRecorder(Protocol):
    """Told about mission changes, with the runtime lock held (``app.runtime.store.RunRecorder``).

    ``live`` is True when called from the control loop before any episode
    restart, so the backend's metrics still describe the mission's episode.
    """

    def sync(self, runtime: Runtime, live: bool) -> None: ...


def _close_planner(planner: Planner) -> None:
    if isinstance(planner, ProcessPlanner):
        try:
            planner.close()
        except Exception:  # noqa: BLE001 - shutting down
            log.exception("closing planner failed")


class Runtime:
    """Owns the backend, the planner, the governor and the mission queue; runs the loop.

    Args:
        settings: app settings.
        backend: a backend to use instead of building one from the settings.
        planner: a planner to use instead of ``settings.planner``.
        clock: monotonic seconds for tick times, command ages and deadlines
            (tests inject one; ``time.monotonic`` otherwise).
        s_per_op: seconds per planner operation for the tick budget (None:
            calibrated at ``start()`` when the planner has ``PlannerParams``).
    """

    def __init__(
        self,
        settings: Settings,
        backend: RobotBackend | None = None,
        planner: Planner | None = None,
        clock: Callable[[], float] = time.monotonic,
        s_per_op: float | None = None,
    ) -> None:
        self.settings = settings
        self._clock = clock
        period_s = 1.0 / settings.tick_hz
        self.tick_budget = None if s_per_op is None else TickBudget(s_per_op, period_s)
        self.deadlines = DeadlineMonitor(period_s)
        #: the soft search's degradation level while ticks run late (``settings.degrade``)
        self.soft_search = SoftSearch(period_s, enabled=settings.degrade)
        self._warm_up = True  # the next tick rebuilds the planner's caches
        self.lock = threading.RLock()
        # Every limit is a setting of the same name.
        self.governor = SafetyGovernor(SafetyLimits(**settings.model_dump(include=_SAFETY_LIMITS)))
        if 1.0 / settings.tick_hz >= settings.teleop_timeout_s:
            log.warning("tick period %.3f s >= teleop timeout %.3f s: teleop cannot drive "
                        "(each command would outlive its timeout)", 1.0 / settings.tick_hz,
                        settings.teleop_timeout_s)
        self.backend = backend if backend is not None else build_backend(settings)
        self.planner: Planner = planner if planner is not None else self._initial_planner()
        self.missions = MissionQueue(max_pending=settings.mission_queue_max)
        self.recorder: MissionRecorder | None = None
        self.mission_control = MissionController(
            self.backend, self.missions, demo=settings.demo, default_seed=settings.seed,
            reset_planner=self._reset_episode, record=self._record_missions,
        )
        self.params_version = 1
        self._encoder = FrameEncoder(settings)
        self._subscribers: list[Subscriber] = []
        #: told about every operator command: ``(kind, data)``, from the caller's thread; must return quickly
        self.operator_listeners: list[Callable[[str, dict[str, Any]], object]] = []
        self._faults: dict[str, str] = {}
        #: checks run every tick (lock held), each returning a fault or "": a non-empty one stops
        #: and holds the robot like any fault (e.g. ``EstopListener.problem``); must return quickly
        self.fault_checks: list[Callable[[], str]] = []
        self._seq = 0
        self._scenario = self.backend.scenario_name or settings.scenario
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_tick_mono: float | None = None
        self._rate_hz = 0.0
        self._last_obs: Observation | None = None
        self._held: Held | None = None  # what held the robot at the last tick (logged on change)
        self._snapshot = Snapshot(
            seq=0, wall_s=time.time(), obs=None, plan=PlanResult.stopped("starting"),
            decision=None, mode="auto", estop=False, drive=DriveStatus(state=DriveState.IDLE),
            faults=(), mission=None, metrics={}, params=planner_params(self.planner),
            params_version=self.params_version, planner=self.planner_name, predictor="",
            scenario=self._scenario,
        )

    # -- lifecycle ----------------------------------------------------------
    def _initial_planner(self) -> Planner:
        names = available_planners()
        if not names:
            raise RuntimeError_("no planner is available")
        name = self.settings.planner if self.settings.planner in names else names[0]
        if name != self.settings.planner:
            log.warning("planner %r not available, using %r", self.settings.planner, name)
        return self._build_planner(name)

    def _build_planner(self, name: str) -> Planner:
        """A registered planner, in its own process when ``settings.planner_process``,
        with ``settings.predictor`` and ``settings.rear_model`` when it takes them."""
        planner: Planner
        if self.settings.planner_process:
            planner = spawn_planner(name, timeout_s=self.settings.planner_timeout_s)
        else:
            planner = make_planner(name)
        choices = {k: v for k, v in (("predictor", self.settings.predictor), ("rear_model", self.settings.rear_model))
                   if v is not None}
        if choices and uses_predictor(name) and isinstance(planner, TunablePlanner):
            planner.set_params(validated_changes(planner.params, choices))
        return planner

    @property
    def planner_name(self) -> str:
        return self.planner.name

    def start(self) -> None:
        """Start the planner process (if any), open the backend, queue the demo mission
        and start the loop thread."""
        if isinstance(self.planner, ProcessPlanner):
            self.planner.start()
        if self.settings.failsafe:
            warm_up_governor()
        if self.tick_budget is None and isinstance(self.params_model(), PlannerParams):
            self.tick_budget = TickBudget(calibrate_s_per_op(), 1.0 / self.settings.tick_hz)
            log.info("tick budget: %.2f ns per planner operation, %.0f ms per tick",
                     self.tick_budget.s_per_op * 1e9, self.tick_budget.budget_s * 1e3)
        with self.lock:
            self.backend.start()
            self.mission_control.start()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="peekpass-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop, send a final stop and close the backend."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self.lock:
            try:
                self.backend.send(Command.stop())
            except Exception:  # noqa: BLE001 - best effort on shutdown
                pass
            self.backend.close()
        _close_planner(self.planner)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def starting(self) -> bool:
        """True until the control loop finished its first tick (the planner may still be compiling)."""
        return self._seq == 0

    # -- reading ------------------------------------------------------------
    @property
    def snapshot(self) -> Snapshot:
        """The latest published snapshot (a plain reference read, no lock)."""
        return self._snapshot

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call ``callback(snapshot)`` after every tick; returns the unsubscribe function."""
        with self.lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self.lock:
                if callback in self._subscribers:
                    self._subscribers.remove(callback)

        return unsubscribe

    def hallway(self) -> tuple[float, float] | None:
        """``(length_m, width_m)`` of the hallway when the backend knows it."""
        return self.mission_control.hallway()

    @property
    def demo(self) -> bool:
        """Whether the demo mission runs (an operator goal turns it off)."""
        return self.mission_control.demo

    @demo.setter
    def demo(self, on: bool) -> None:
        self.mission_control.demo = on

    # -- commands (REST, viser) -----------------------------------------------
    def params_model(self) -> Any:
        """The planner's parameter model itself (None when it has none)."""
        return self.planner.params if isinstance(self.planner, TunablePlanner) else None

    def warnings(self) -> tuple[str, ...]:
        """Recent warnings, oldest first (each planner deadline miss)."""
        return tuple(self.deadlines.warnings)

    def update_params(self, changes: dict[str, Any]) -> dict[str, Any]:
        """Apply a partial parameter update; effective on the next tick.

        The one validation of a change: the planner's own model builds the new set
        (``planner.state.validated_changes``), the deploy-time floor of the hidden speed
        bound and the tick budget check it, and the planner takes it as it is
        (``TunablePlanner.set_params``).

        Raises:
            NotSupported: the planner has no tunable parameters.
            pydantic.ValidationError: from the planner's model, naming the field.
            ParamRefused: a ``hidden_speed_bound_mps`` below ``settings.hidden_speed_bound_mps``.
            app.runtime.tick_budget.TooCostly: the new set's estimated tick cost exceeds
                half the tick period (``fields`` names the culprits).
        """
        with self.lock:
            planner = self.planner
            if not isinstance(planner, TunablePlanner):
                raise NotSupported(f"planner {self.planner_name!r} has no tunable parameters")
            if changes:
                current = planner.params
                new = validated_changes(current, changes)  # raises ValidationError first
                if isinstance(new, PlannerParams):
                    self._check_hidden_speed_floor(new, changes)
                    if self.tick_budget is not None and isinstance(current, PlannerParams):
                        self.tick_budget.check(current, new, tuple(changes))
                planner.set_params(new)
                self.params_version += 1
                self._warm_up = True
                self._operator("params", changes=changes, params_version=self.params_version)
            return planner_params(planner)

    def _check_hidden_speed_floor(self, new: PlannerParams, changes: dict[str, Any]) -> None:
        """Refuse a change that lowers the planner's hidden speed bound below the deploy-time floor
        (the dashboard may raise the bound, never lower it)."""
        floor = self.settings.hidden_speed_bound_mps
        if "hidden_speed_bound_mps" in changes and new.hidden_speed_bound_mps < floor:
            raise ParamRefused(
                "hidden_speed_bound_mps",
                f"hidden_speed_bound_mps {new.hidden_speed_bound_mps:g} m/s is below the deploy-time floor "
                f"{floor:g} m/s (PEEKPASS_HIDDEN_SPEED_BOUND_MPS): the dashboard may raise the bound, "
                "never lower it",
            )

    def params(self) -> dict[str, Any]:
        """Parameters in effect now. No lock: planners swap their (frozen) params
        model in one assignment, so a plain read never sees half an update and
        never waits for a planning tick."""
        return planner_params(self.planner)

    def set_planner(self, name: str) -> str:
        """Switch planner by name (built outside the lock, swapped under it).

        Raises: planner.registry.UnknownPlannerError.
        """
        new = self._build_planner(name)
        if isinstance(new, ProcessPlanner):
            new.start()
        if self.tick_budget is None and isinstance(new, TunablePlanner) and isinstance(new.params, PlannerParams):
            self.tick_budget = TickBudget(calibrate_s_per_op(), 1.0 / self.settings.tick_hz)
        with self.lock:
            old, self.planner = self.planner, new
            self.params_version += 1
            self._warm_up = True
        _close_planner(old)
        self._operator("planner", name=self.planner_name)
        return self.planner_name

    def set_mode(self, mode: Mode) -> None:
        self.governor.set_mode(mode)
        self._operator("mode", mode=str(mode))

    def teleop(self, v_mps: float, omega_radps: float) -> None:
        self.governor.teleop(Command(v_mps, omega_radps), self._clock())
        self._operator("teleop", v_mps=v_mps, omega_radps=omega_radps)

    def estop(self, reason: str = "operator e-stop") -> None:
        """Latch the e-stop and send a stop at once, without waiting for the loop's tick.

        Backends accept ``send`` from any thread (the CAN backend locks its
        setpoint; the simulator stores the command); the loop re-checks the
        e-stop right before its own send, so it cannot overwrite this stop.
        """
        self.governor.estop(reason)
        self._operator("estop", reason=reason)
        try:
            self.backend.send(Command.stop())
        except BackendError as exc:
            log.warning("immediate e-stop send failed (the next tick stops): %s", exc)

    def reset_estop(self) -> bool:
        """Clear the e-stop and latched drive faults; the planner stays on hold until the
        operator resumes it (``set_mode``), whatever was reset (no automatic restart)."""
        was = self.governor.reset_estop()
        with self.lock:
            try:
                self.backend.reset_faults()
            except BackendError as exc:
                self._faults["backend"] = f"reset failed: {exc}"
            self._faults.pop("planner", None)
        self._operator("estop_reset", was_latched=was)
        return was

    def add_mission(self, x_m: float, y_m: float, tolerance_m: float) -> Mission:
        """Queue a goal.

        Raises:
            InvalidRequest: goal outside the hallway or inside a wall.
            NotSupported: the simulated episode has ended (reset the simulation first).
            Conflict: the mission queue is full (``settings.mission_queue_max``).
        """
        with self.lock:
            mission = self.mission_control.add(x_m, y_m, tolerance_m, self._last_obs)
        self._operator("mission", mission_id=mission.mission_id, goal=[x_m, y_m], tolerance_m=tolerance_m)
        return mission

    def cancel_mission(self, mission_id: str) -> Mission | None:
        with self.lock:
            mission = self.mission_control.cancel(mission_id)
        self._operator("mission_cancel", mission_id=mission_id, found=mission is not None)
        return mission

    def reset_sim(self, **kwargs: Any) -> None:
        """Reset the simulator (scenario, seed, human_speed, ...).

        Raises: NotSupported on backends without a simulated world; sim.scenarios.ScenarioError.
        """
        with self.lock:
            try:
                self.backend.reset(**{k: v for k, v in kwargs.items() if v is not None})
            except BackendNotSupported:
                raise NotSupported(
                    f"backend {self.backend.name!r} has no simulator to reset"
                ) from None
            self.planner.reset()
            self.governor.reset_failsafe()
            self._scenario = str(self.backend.scenario_name or kwargs.get("scenario"))
            self._last_obs = None
            self.mission_control.episode_reset()
        self._operator("sim_reset", **{k: v for k, v in kwargs.items() if v is not None})

    def _reset_episode(self) -> None:
        """A new episode (demo lap, mission reset): the planner's and the governor's memory go."""
        self.planner.reset()
        self.governor.reset_failsafe()

    def set_demo(self, on: bool) -> None:
        with self.lock:
            self.mission_control.set_demo(on)
        self._operator("demo", on=on)

    def _operator(self, kind: str, **data: Any) -> None:
        """Tell the operator listeners (the recording) about a command that took effect."""
        for callback in list(self.operator_listeners):
            try:
                callback(kind, data)
            except Exception:  # noqa: BLE001 - record keeping must never refuse a command
                log.exception("operator listener failed")

    # -- internals (lock held) --------------------------------------------------
    def _record_missions(self, live: bool) -> None:
        if self.recorder is None:
            return
        try:
            self.recorder.sync(self, live)
        except Exception:  # noqa: BLE001 - record keeping must never stop the robot's loop
            log.exception("mission recorder failed")

    # -- the loop -----------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / self.settings.tick_hz
        deadline = time.monotonic()
        while not self._stop.is_set():
            self.tick()
            deadline += period
            if self.settings.realtime:
                delay = deadline - time.monotonic()
                if delay < -period:
                    deadline = time.monotonic()
                elif delay > 0:
                    self._stop.wait(delay)
            else:
                self._stop.wait(0.0)

    def tick(self) -> Snapshot:
        """Run one control tick and publish its snapshot (called by the loop thread)."""
        t0 = time.perf_counter()
        now = self._clock()
        period = 1.0 / self.settings.tick_hz
        if self._last_tick_mono is not None:
            elapsed = now - self._last_tick_mono
            if elapsed > 0:
                self._rate_hz = 0.8 * self._rate_hz + 0.2 / elapsed if self._rate_hz else 1 / elapsed
        dt = period
        if self.settings.realtime and self._last_tick_mono is not None:
            dt = min(max(now - self._last_tick_mono, 1e-3), 3 * period)
        self._last_tick_mono = now
        with self.lock:
            obs = self._observe()
            planner = self.planner
        # Planning runs without the lock, so REST and viser changes never wait for it.
        plan_started = self._clock()
        degraded: Degraded | None = None
        if obs is None:
            plan = PlanResult.stopped("no observation")
        else:
            plan, degraded = self._plan(planner, obs)
        plan_s = self._clock() - plan_started
        with self.lock:
            if obs is not None:
                self._check_deadline(plan_s)
            snapshot = self._act(obs, plan, now, dt, t0, degraded)
            hallway = self.hallway()
            subscribers = list(self._subscribers)
        if obs is not None:  # how late this tick ran sets the next ticks' soft search
            self.soft_search.record(snapshot.seq, self._clock() - now)
        # Encoding reads only the immutable snapshot: outside the lock (the loop thread owns the encoder).
        snapshot = self._encoder.encode(snapshot, hallway)
        self._snapshot = snapshot
        for callback in subscribers:
            try:
                callback(snapshot)
            except Exception:  # noqa: BLE001 - a viewer must never stop the loop
                log.exception("snapshot subscriber failed")
        return snapshot

    def _check_deadline(self, plan_s: float) -> None:
        """Every planning overrun is a warning; a run of them (or a gross one) a fault."""
        self.deadlines.record(self._seq + 1, plan_s, warm_up=self._warm_up)
        self._warm_up = False
        if self.deadlines.fault:
            self._faults["deadline"] = self.deadlines.fault
        else:
            self._faults.pop("deadline", None)

    def _observe(self) -> Observation | None:
        try:
            obs = self.backend.observe()
        except BackendError as exc:
            self._faults["backend"] = f"observe failed: {exc}"
            return None
        self._faults.pop("backend", None)
        self._last_obs = obs
        return obs

    def _act(
        self, obs: Observation | None, plan: PlanResult, now: float, dt: float, t0: float,
        degraded: Degraded | None = None,
    ) -> Snapshot:
        """Govern, send, advance, update missions and build the snapshot, not yet encoded (lock held)."""
        driven = self.missions.active  # the mission this tick's observation, plan and step belong to
        drive = self.backend.status()
        checked = tuple(fault for fault in (check() for check in self.fault_checks) if fault)
        faults = tuple(drive.faults) + tuple(self._faults.values()) + checked
        decision: Decision | None = None
        if obs is not None:
            self.governor.planner_command(plan.command, now)
            # the command stays in force until the next tick, one period from now
            decision = self.governor.govern(
                now, obs.robot, obs.tracks, obs.robot_radius_m, faults,
                hold_s=1.0 / self.settings.tick_hz, obs=obs, admitted=admitted(plan),
                hidden_speed_bound_mps=hidden_speed_bound(self.params_model()),
            )
            command = decision.command
        else:
            command = Command.stop()
            if faults:  # e.g. observe failed: no automatic restart when it recovers
                self.governor.hold("fault: " + "; ".join(faults))
        if self.governor.estopped:  # latched while this tick was planning
            command = Command.stop()
        try:
            self.backend.send(command)
            self._faults.pop("send", None)
        except BackendError as exc:
            self._faults["send"] = f"send failed: {exc}"
        try:
            self.backend.advance(dt)
        except BackendError as exc:
            self._faults["backend"] = f"advance failed: {exc}"
        tick_faults = tuple(drive.faults) + tuple(self._faults.values()) + checked  # with this tick's send/advance
        held = held_by(decision, tick_faults)
        self._log_held(held)
        metrics = plain_metrics(self.backend.metrics())  # this step's, before a new demo lap resets
        metrics["governor_clips"] = self.governor.failsafe_clips
        metrics["governor_admitted_clips"] = self.governor.admitted_clips
        if obs is not None:
            self.mission_control.update(obs, can_move=held is None)
        self._seq += 1
        snapshot = Snapshot(
            seq=self._seq,
            wall_s=time.time(),
            obs=obs,
            plan=plan,
            decision=decision,
            mode=self.governor.mode,
            estop=self.governor.estopped,
            drive=drive,
            faults=tick_faults,
            mission=self.missions.active,
            metrics=metrics,
            params=planner_params(self.planner),
            params_version=self.params_version,
            planner=self.planner_name,
            predictor=predictor_name(self.planner, plan),
            scenario=self._scenario,
            truth=self._truth(),
            tick_ms=(time.perf_counter() - t0) * 1e3,
            rate_hz=self._rate_hz,
            held=held,
            demo=self.mission_control.demo,
            degraded=degraded,
        )
        return self._of_driven(snapshot, driven)

    def _of_driven(self, snapshot: Snapshot, driven: Mission | None) -> Snapshot:
        """``snapshot`` naming the mission its tick drove, as it stands after the tick (e.g. just
        finished), not the one the tick activated: the tick that ends a mission is that mission's
        last (its recording's too), never the next demo lap's first."""
        current = None if driven is None else self.missions.get(driven.mission_id)
        return snapshot if snapshot.mission is current else replace(snapshot, mission=current)

    def _log_held(self, held: Held | None) -> None:
        """Log when the robot becomes held, changes what holds it, or is released (not every tick)."""
        before, self._held = self._held, held
        if (None if before is None else before.kind) == (None if held is None else held.kind):
            return
        if held is None:
            log.info("robot released: it may move again")
        else:
            log.warning("robot held (%s): %s", held.kind, held.reason)

    def _plan(self, planner: Planner, obs: Observation) -> tuple[PlanResult, Degraded | None]:
        """The planner's tick, with a smaller soft search while ticks run late (``soft_search``):
        the plan and what was shrunk (None: planned as set)."""
        degraded: Degraded | None = None
        try:
            shrunk = None
            if isinstance(planner, SoftSearchPlanner) and isinstance(planner.params, PlannerParams):
                params = planner.params
                shrunk = self.soft_search.params_for(params)
                if shrunk is not None:
                    degraded = self.soft_search.state(params, shrunk)
                    plan = planner.plan_with(obs, shrunk)
            if shrunk is None:
                plan = planner.plan(obs)
        except Exception as exc:  # noqa: BLE001 - the loop must go on
            log.exception("planner failed")
            self._faults["planner"] = f"planner error: {type(exc).__name__}: {exc}"
            return PlanResult.stopped(f"planner error: {exc}"), degraded
        if not plan.command.is_finite():
            self._faults["planner"] = "planner returned a non-finite command"
            return PlanResult.stopped("non-finite command"), degraded
        self._faults.pop("planner", None)
        return plan, degraded

    def _truth(self) -> dict[str, Any]:
        truth = self.backend.truth()
        if truth is None:
            return {}
        return {"humans_W": truth.humans_W, "radii_m": truth.radii_m, "velocities_W": truth.velocities_W}
