"""The safety governor: the last word between planner/teleop and every robot backend.

It sits outside the planner of Sharma & How ("Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways") so that no
planner bug, slider value or API call can make the robot unsafe. Layers, in the
order they act on each tick:

1. Arbitration: latched e-stop > drive fault > teleop > planner.
2. Command timeout: a source is only used while its last command is fresh
   (planner: ``command_timeout_s``; teleop: ``teleop_timeout_s``, hold-to-drive).
   Nothing fresh -> zero velocity. A command sent at a tick stays in force
   until the next one, so teleop counts as fresh only while it will still be
   fresh at the end of that hold (``hold_s``): silence gets a zero command at
   the last tick within the timeout, not at the first one after it.
3. Non-finite commands -> zero velocity.
4. Velocity limits (``v_max``, ``omega_max``; teleop has its own lower cap).
5. Acceleration limits relative to the last output (stops bypass them: braking
   is left to the drive).
6. Speed-and-separation clamp in the spirit of ISO/TS 15066: the robot's
   closing speed towards each seen human is bounded by
   ``k * (d - d_min)``, ``d`` the surface-to-surface distance. Motion away from
   or sideways to a human is not restricted by that human. ``k`` and ``d_min``
   come from deploy-time settings; no runtime parameter can loosen them.
7. The fail-safe (``safety.law``): the planner's test against people from
   unseen space (``planner.failsafe``), with the governor's own travel-time
   field, on whatever is commanded, teleop included. An admissible command
   passes and its contingency is stored; braking is never refused; a planner
   command refused only for a wall is steered (its speed with the nearest
   admissible turn rate; teleop is only slowed);
   anything else is clipped to the largest admissible fraction of it, or the
   stored contingency runs. It needs the tick's ``Observation`` (``govern(..., obs=...)``).

On a hold, a fault (a planner deadline fault included) or a stale planner
command the governor sends the stored contingency's twist, at least braking at
the limit from the robot's speed, instead of a hard zero: the robot brakes along
the path the test verified. The e-stop and teleop silence (hold-to-drive) stay
hard zeros.

The e-stop latches: it clears only on an explicit ``reset_estop()``. No
automatic restart (ISO 3691-4): an e-stop, any fault the governor sees and any
reset put the planner on hold, and it stays on hold after the cause is gone
until the operator resumes it (``resume()`` or ``set_mode()``); only a fresh
teleop command moves the robot before that.
All times are passed in (monotonic seconds), so every layer is unit-testable.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Literal

import numpy as np

from planner.state import Command, HumanTrack, Observation, RobotState
from safety.law import FailsafeGate, GateOutcome

Mode = Literal["auto", "teleop"]


class Source(StrEnum):
    """Which layer decided the command sent this tick.

    ``ESTOP``: the latched e-stop; ``FAULT``: an active drive or runtime fault;
    ``HOLD``: the planner waits for a resume after a fault, an e-stop or a reset;
    ``TIMEOUT``: the driving source's last command is stale (teleop silence);
    ``TELEOP``, ``PLANNER``: the command of that source.
    """

    ESTOP = "estop"
    FAULT = "fault"
    HOLD = "hold"
    TELEOP = "teleop"
    PLANNER = "planner"
    TIMEOUT = "timeout"


#: sources under which the robot is held (it cannot move this tick)
HOLDING_SOURCES = frozenset({Source.ESTOP, Source.FAULT, Source.HOLD, Source.TIMEOUT})


@dataclass(frozen=True)
class SafetyLimits:
    """Deploy-time limits of the governor (read once, never changed at runtime).

    Attributes:
        v_max_mps: absolute speed limit [m/s].
        omega_max_radps: absolute turn-rate limit [rad/s].
        accel_max_mps2: linear acceleration limit [m/s^2].
        ang_accel_max_radps2: angular acceleration limit [rad/s^2].
        command_timeout_s: planner command freshness [s].
        teleop_timeout_s: teleop command freshness [s].
        separation_gain_per_s: ``k`` of the separation clamp [1/s].
        separation_min_m: ``d_min`` of the separation clamp [m].
        teleop_v_max_mps: teleop speed cap [m/s].
        failsafe: apply the fail-safe (when ``govern`` gets an observation).
        hidden_speed_bound_mps: deploy-time floor of a hidden person's top speed [m/s]
            (``govern``'s ``hidden_speed_bound_mps`` may raise it, never lower it).
    """

    v_max_mps: float = 3.0
    omega_max_radps: float = 2.5
    accel_max_mps2: float = 3.0
    ang_accel_max_radps2: float = 6.0
    command_timeout_s: float = 0.5
    teleop_timeout_s: float = 0.5
    separation_gain_per_s: float = 1.5
    separation_min_m: float = 0.15
    teleop_v_max_mps: float = 1.5
    failsafe: bool = True
    hidden_speed_bound_mps: float = 1.5

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class Decision:
    """What the governor sent this tick and why.

    Attributes:
        command: the twist handed to the backend.
        source: the layer that decided it.
        reasons: active restrictions, e.g. ``"separation clamp: 0.42 m"``.
        requested: the twist the chosen source asked for (before limits).
        nearest_human_m: surface distance to the nearest seen human [m] (inf if none).
        v_allowed_mps: the separation clamp's closing-speed bound towards that human [m/s].
        failsafe_v_bound_mps: the fail-safe's speed bound at the robot's pose [m/s] (nan: not tested).
        failsafe_margin_s: least ``T(p(t)) - t`` along the sent command's contingency [s]
            (inf: nobody hidden gets near; nan: not tested).
        failsafe_clipped: the fail-safe changed the command this tick.
        failsafe_contingency: the stored contingency runs this tick (nothing admissible, or a hold).
        failsafe_steered: the fail-safe sent the command with another turn rate (refused only for
            a wall; ``failsafe_clipped`` too).
    """

    command: Command
    source: Source
    reasons: tuple[str, ...]
    requested: Command
    nearest_human_m: float
    v_allowed_mps: float
    failsafe_v_bound_mps: float = math.nan
    failsafe_margin_s: float = math.nan
    failsafe_clipped: bool = False
    failsafe_contingency: bool = False
    failsafe_steered: bool = False


@dataclass(frozen=True)
class Held:
    """Why the robot cannot move this tick.

    Attributes:
        kind: ``estop``, ``fault``, ``hold`` or ``timeout`` (a ``Source`` value).
        reason: the governor's reason, e.g. ``"e-stop latched: operator e-stop"``.
    """

    kind: Source
    reason: str


def held_by(decision: Decision | None, faults: tuple[str, ...] = ()) -> Held | None:
    """What holds the robot after a tick's ``decision`` (None: it may move).

    A tick without a decision (no observation) is held by its ``faults`` when
    it has any; without either (before the first tick) nothing is known to hold it.
    """
    if decision is None:
        return Held(Source.FAULT, "; ".join(faults)) if faults else None
    if decision.source not in HOLDING_SOURCES:
        return None
    return Held(Source(decision.source), decision.reasons[0] if decision.reasons else str(decision.source))


@dataclass(frozen=True)
class _Stamped:
    command: Command
    time_s: float


def separation_bound(
    robot: RobotState,
    robot_radius_m: float,
    tracks: tuple[HumanTrack, ...],
    direction: float,
    gain_per_s: float,
    d_min_m: float,
) -> tuple[float, float, float]:
    """The largest speed along ``direction * heading`` the separation clamp allows.

    Args:
        robot: current robot state.
        robot_radius_m: robot body radius [m].
        tracks: seen humans.
        direction: +1 driving forward, -1 reversing.
        gain_per_s: ``k`` [1/s].
        d_min_m: ``d_min`` [m].

    Returns:
        ``(v_bound_mps, nearest_m, nearest_bound_mps)``: the speed bound over
        all humans (inf when none constrains), the surface distance to the
        nearest human and the closing-speed bound towards that one.
    """
    if not tracks:
        return math.inf, math.inf, math.inf
    positions = np.array([t.position_W for t in tracks], dtype=float).reshape(-1, 2)
    radii = np.array([t.radius_m for t in tracks], dtype=float)
    offset = positions - robot.position_W
    centre = np.linalg.norm(offset, axis=1)
    surface = centre - radii - robot_radius_m
    closing_bound = np.maximum(0.0, gain_per_s * (surface - d_min_m))
    heading = direction * np.array([math.cos(robot.theta_rad), math.sin(robot.theta_rad)])
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_phi = np.where(centre > 1e-9, offset @ heading / np.maximum(centre, 1e-9), 1.0)
    # closing speed = v * cos_phi <= bound  ->  v <= bound / cos_phi (only when approaching)
    bounds = np.where(cos_phi > 1e-6, closing_bound / np.maximum(cos_phi, 1e-6), math.inf)
    nearest = int(np.argmin(surface))
    return float(bounds.min()), float(surface[nearest]), float(closing_bound[nearest])


class SafetyGovernor:
    """Arbitrates and limits commands; thread-safe (REST, viser and the loop call it)."""

    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        self._lock = threading.Lock()
        self._estop_reason = ""
        self._mode: Mode = "auto"
        self._teleop: _Stamped | None = None
        self._planner: _Stamped | None = None
        self._last = Command.stop()
        self._last_time_s: float | None = None
        self._hold_reason = ""
        self.gate = FailsafeGate(self.limits.v_max_mps, self.limits.hidden_speed_bound_mps)
        #: ticks where the fail-safe changed the command, and those of them where the planner's
        #: plan was admitted by its own test (the same law: expect about 0)
        self.failsafe_clips = 0
        self.admitted_clips = 0
        #: ticks of those where it steered a command refused only for a wall
        self.failsafe_steers = 0

    # -- operator inputs ----------------------------------------------------
    def estop(self, reason: str = "operator e-stop") -> None:
        """Latch the e-stop: zero velocity until ``reset_estop()``."""
        with self._lock:
            self._estop_reason = reason or "e-stop"
            self._hold_locked("e-stop")

    def hold(self, reason: str) -> None:
        """Put the planner on hold until ``resume()`` (faults, resets); drops old commands."""
        with self._lock:
            self._hold_locked(reason)

    def _hold_locked(self, reason: str) -> None:
        self._hold_reason = reason or "hold"
        self._teleop = None
        self._planner = None

    def reset_estop(self, reason: str = "reset") -> bool:
        """Clear a latched e-stop; returns whether one was latched.

        Whatever was reset (e-stop, drive faults, or nothing), the planner is
        on hold afterwards until the operator resumes it (``resume()``,
        ``set_mode()``); old commands are dropped, and only a fresh teleop
        command moves the robot before that.
        """
        with self._lock:
            was = bool(self._estop_reason)
            self._estop_reason = ""
            if not self._hold_reason:  # else keep the first cause (e-stop, fault) on display
                self._hold_locked(reason)
            else:
                self._teleop = None
                self._planner = None
            return was

    def resume(self) -> None:
        """Let the planner drive again after a hold (no-op while the e-stop is latched).

        A fault still present when the planner is resumed puts it back on hold
        at the next ``govern``.
        """
        with self._lock:
            if not self._estop_reason:
                self._hold_reason = ""

    @property
    def on_hold(self) -> bool:
        """The planner waits for an explicit resume (after a fault, a reset or an e-stop)."""
        return bool(self._hold_reason) and not self._estop_reason

    @property
    def hold_reason(self) -> str:
        """Why the planner is on hold ('' when it is not)."""
        return self._hold_reason if self.on_hold else ""

    @property
    def estopped(self) -> bool:
        return bool(self._estop_reason)

    @property
    def estop_reason(self) -> str:
        return self._estop_reason

    @property
    def mode(self) -> Mode:
        return self._mode

    def set_mode(self, mode: Mode) -> None:
        """``auto``: planner drives (a fresh teleop command still overrides it).
        ``teleop``: only teleop drives; planner output is ignored."""
        if mode not in ("auto", "teleop"):
            raise ValueError(f"mode must be 'auto' or 'teleop', got {mode!r}")
        with self._lock:
            self._mode = mode
            self._teleop = None
            if not self._estop_reason:
                self._hold_reason = ""

    def teleop(self, command: Command, now_s: float) -> None:
        """Record a teleop command, valid for ``teleop_timeout_s``."""
        with self._lock:
            self._teleop = _Stamped(command, now_s)

    def planner_command(self, command: Command, now_s: float) -> None:
        """Record the planner's command, valid for ``command_timeout_s``."""
        with self._lock:
            self._planner = _Stamped(command, now_s)

    def reset_failsafe(self) -> None:
        """Forget the episode's fail-safe memory (a new episode: the robot was moved)."""
        with self._lock:
            self.gate.reset()

    # -- per tick -----------------------------------------------------------
    def govern(
        self,
        now_s: float,
        robot: RobotState,
        tracks: tuple[HumanTrack, ...] = (),
        robot_radius_m: float = 0.3,
        faults: tuple[str, ...] = (),
        hold_s: float = 0.0,
        obs: Observation | None = None,
        admitted: bool = False,
        hidden_speed_bound_mps: float | None = None,
    ) -> Decision:
        """Decide the twist to send at ``now_s`` [s].

        Args:
            now_s: monotonic time of this tick [s].
            robot: current robot state.
            tracks: seen humans.
            robot_radius_m: robot body radius [m].
            faults: active drive and runtime faults (any of them stops and holds).
            hold_s: how long the decided command stays in force, i.e. until the
                next tick [s]; a teleop command is used only if it is still
                fresh at ``now_s + hold_s``.
            obs: this tick's observation; the fail-safe tests the command against
                it (None: no test this tick).
            admitted: the planner's own fail-safe admitted its plan (a clip of it is
                counted in ``admitted_clips``).
            hidden_speed_bound_mps: the planner's hidden speed bound, when it has one
                (raises ``SafetyLimits.hidden_speed_bound_mps``, never lowers it).
        """
        with self._lock:
            decision = self._decide(now_s, robot, tracks, robot_radius_m, faults, hold_s)
            if obs is not None and self.limits.failsafe:
                decision = self._failsafe(decision, obs, hold_s, admitted, hidden_speed_bound_mps)
            self._last = decision.command
            self._last_time_s = now_s
            return decision

    def _failsafe(
        self, decision: Decision, obs: Observation, hold_s: float, admitted: bool, bound_mps: float | None
    ) -> Decision:
        """The fail-safe layer: test a driving command; run the stored contingency when held."""
        if decision.source is Source.ESTOP or (decision.source is Source.TIMEOUT and self._mode == "teleop"):
            return decision  # a hard zero: the e-stop, and teleop's hold-to-drive on silence
        if decision.source in HOLDING_SOURCES:
            along = self.gate.contingency_command(obs, hold_s)
            if along == decision.command:
                return decision
            return replace(
                decision, command=along, failsafe_contingency=True,
                reasons=(*decision.reasons, "running the stored contingency"),
            )
        outcome: GateOutcome = self.gate.gate(
            obs, decision.command, hold_s, bound_mps, steer=decision.source is Source.PLANNER
        )
        decision = replace(
            decision,
            command=outcome.command,
            failsafe_v_bound_mps=outcome.v_bound_mps,
            failsafe_margin_s=outcome.margin_s,
            failsafe_clipped=outcome.clipped,
            failsafe_contingency=outcome.contingency,
            failsafe_steered=outcome.steered,
            reasons=(*decision.reasons, outcome.reason) if outcome.reason else decision.reasons,
        )
        if outcome.clipped:
            self.failsafe_clips += 1
            self.failsafe_steers += int(outcome.steered)
            if admitted and decision.source is Source.PLANNER:
                self.admitted_clips += 1
        return decision

    def _decide(
        self,
        now_s: float,
        robot: RobotState,
        tracks: tuple[HumanTrack, ...],
        robot_radius_m: float,
        faults: tuple[str, ...],
        hold_s: float,
    ) -> Decision:
        lim = self.limits
        stop = Command.stop()
        _, nearest, nearest_bound = separation_bound(
            robot, robot_radius_m, tracks, 1.0, lim.separation_gain_per_s, lim.separation_min_m
        )

        def halt(source: Source, reason: str, requested: Command = stop) -> Decision:
            return Decision(stop, source, (reason,), requested, nearest, nearest_bound)

        if self._estop_reason:
            return halt(Source.ESTOP, f"e-stop latched: {self._estop_reason}")
        if faults:
            # No automatic restart once the fault is gone: the planner waits for a resume.
            self._hold_locked("fault: " + "; ".join(faults))
            return halt(Source.FAULT, "fault: " + "; ".join(faults))

        teleop_fresh = (
            self._teleop is not None
            and now_s + max(0.0, hold_s) - self._teleop.time_s <= lim.teleop_timeout_s
        )
        planner_fresh = (
            self._mode == "auto"
            and not self._hold_reason
            and self._planner is not None
            and now_s - self._planner.time_s <= lim.command_timeout_s
        )
        if teleop_fresh and self._teleop is not None:
            source, requested, v_cap = Source.TELEOP, self._teleop.command, lim.teleop_v_max_mps
        elif planner_fresh and self._planner is not None:
            source, requested, v_cap = Source.PLANNER, self._planner.command, lim.v_max_mps
        else:
            if self._hold_reason and self._mode == "auto":
                return halt(Source.HOLD, f"on hold after {self._hold_reason}: resume to drive")
            what = "teleop" if self._mode == "teleop" else "planner"
            return halt(Source.TIMEOUT, f"no fresh {what} command")
        if not requested.is_finite():
            return halt(source, "non-finite command", requested)

        reasons: list[str] = []
        v = float(np.clip(requested.v_mps, -min(v_cap, lim.v_max_mps), min(v_cap, lim.v_max_mps)))
        w = float(np.clip(requested.omega_radps, -lim.omega_max_radps, lim.omega_max_radps))
        if (v, w) != (requested.v_mps, requested.omega_radps):
            reasons.append("velocity limit")

        if self._last_time_s is not None:
            dt = max(0.0, now_s - self._last_time_s)
            dv = lim.accel_max_mps2 * dt
            dw = lim.ang_accel_max_radps2 * dt
            v_acc = float(np.clip(v, self._last.v_mps - dv, self._last.v_mps + dv))
            w_acc = float(np.clip(w, self._last.omega_radps - dw, self._last.omega_radps + dw))
            # Slowing down towards zero is never held back by the ramp.
            if abs(v) < abs(self._last.v_mps) and v * self._last.v_mps >= 0.0:
                v_acc = v
            if abs(w) < abs(self._last.omega_radps) and w * self._last.omega_radps >= 0.0:
                w_acc = w
            if (v_acc, w_acc) != (v, w):
                reasons.append("acceleration limit")
            v, w = v_acc, w_acc

        direction = 1.0 if v >= 0.0 else -1.0
        bound, _, _ = separation_bound(
            robot, robot_radius_m, tracks, direction, lim.separation_gain_per_s,
            lim.separation_min_m,
        )
        if abs(v) > bound:
            v = direction * bound
            reasons.append(f"separation clamp: {nearest:.2f} m")
        return Decision(Command(v, w), source, tuple(reasons), requested, nearest, nearest_bound)
