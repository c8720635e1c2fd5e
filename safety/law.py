"""The governor's fail-safe: the planner's law against people from unseen space, on every command.

The planner (``planner.failsafe``, docs/PLANNER.md "Fail-safe") admits a candidate only when its
contingency (the candidate for one tick, then braking to rest after 0 and after the actuation
latency) keeps ahead of every hidden person who moves at most ``hidden_speed_bound_mps``, and
stores the last admissible contingency. The governor applies the same test, with the same code
(``check_paths`` on ``contingency_paths``), to whatever is commanded, teleop included:

- an admissible command passes and its contingency becomes the governor's stored one;
- a command that brakes (slower than the robot by at least half the braking limit over the
  tick, at rest, or no faster than the stored contingency now) is never refused;
- a command refused only for a wall (its contingency keeps ahead of every hidden person but its
  swept disc meets the map) is steered: the commanded speed with the admissible turn rate nearest
  the commanded one, among the stored contingency's and ``STEER_LEVELS`` across what the drive
  can reach in the tick (slowing along the arc alone could hold a robot against a wall for good;
  teleop is only slowed, its operator steers);
- any other command is clipped to the largest admissible fraction of it (speed and turn rate
  scaled together, so the arc keeps its curvature, ``CLIP_LEVELS`` fractions);
- when no fraction is admissible the stored contingency runs (braking at the limit from here
  when none is stored).

On a hold, a fault or a stale planner command the governor runs the stored contingency instead
of a hard zero (``FailsafeGate.contingency_command``): at least braking at the limit from the
robot's speed now.

The planner may run in a child process (``app.runtime.planner_process``), so the gate builds its own
travel-time field from the observation and keeps its own emergence memory; nothing the planner
computed is trusted here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from planner.config import PlannerParams
from planner.failsafe import (
    Contingency,
    EmergenceMemory,
    FailsafeLimits,
    MapClearance,
    TravelTimeField,
    check_paths,
    contingency_paths,
    speed_bound_mps,
    travel_time_field,
)
from planner.fast import failsafe as fast_failsafe
from planner.primitives import PrimitiveLibrary, rollout
from planner.state import Command, Observation, PlanResult, RobotState

__all__ = ["CLIP_LEVELS", "STEER_LEVELS", "FailsafeGate", "GateOutcome", "admitted", "hidden_speed_bound", "warm_up"]

#: Fractions of a refused command tried, largest first (the last, 0, brakes).
CLIP_LEVELS = np.linspace(1.0, 0.0, 9)
#: Turn rates tried for a command refused only for a wall: the robot's turn rate plus these
#: fractions of the most the drive can change it in a tick (``omega_acc_max_radps2 * tick``).
STEER_LEVELS = np.linspace(-1.0, 1.0, 9)
#: Below this a contingency's speed is rest: the held command is a stop [m/s].
REST_MPS = 1e-3
#: A command counts as braking when it is at least this fraction of the braking limit slower.
BRAKING_FRACTION = 0.5


@dataclass(frozen=True)
class GateOutcome:
    """What the gate made of one command.

    Attributes:
        command: the twist to send.
        admissible: the command asked for passed the test as it was.
        clipped: the gate changed the command (a smaller fraction or the stored contingency).
        contingency: the stored contingency runs (nothing admissible, or a hold).
        braking: the command brakes and passed although the test refused it.
        steered: the command was refused only for a wall and the gate sent it with another turn
            rate (``clipped`` too).
        margin_s: least ``T(p(t)) - t`` along the sent command's contingency [s] (inf: no hidden
            person gets within the longest contingency; nan: not tested).
        v_bound_mps: ``failsafe_v_bound_mps`` of the governor's field [m/s].
        reason: the governor's reason ('' when the command passed as it was).
    """

    command: Command
    admissible: bool
    clipped: bool
    contingency: bool
    braking: bool
    margin_s: float
    v_bound_mps: float
    reason: str = ""
    steered: bool = False


class FailsafeGate:
    """The governor's fail-safe state: emergence memory, the map's clearance, the stored contingency.

    Args:
        v_max_mps: the governor's speed limit (the longest contingency brakes from it) [m/s].
        hidden_speed_bound_mps: deploy-time floor of the hidden person's top speed [m/s].
        params: the planner parameters whose fail-safe numbers are used (human radius, braking
            and turn-rate limits, actuation latency, field resolution, emergence hold); the
            planner's defaults when None.
    """

    def __init__(self, v_max_mps: float, hidden_speed_bound_mps: float, params: PlannerParams | None = None) -> None:
        self.v_max_mps = float(v_max_mps)
        self.floor_mps = float(hidden_speed_bound_mps)
        self.params = params if params is not None else PlannerParams()
        self.memory = EmergenceMemory()
        self.stored: Contingency | None = None
        self._clearance_key: tuple[object, ...] | None = None
        self._clearance: MapClearance | None = None
        self._limits_key: tuple[float, ...] | None = None
        self._limits: FailsafeLimits | None = None
        self.last_field: TravelTimeField | None = None

    def reset(self) -> None:
        """Forget the episode: emergence memory and stored contingency."""
        self.memory.reset()
        self.stored = None
        self.last_field = None

    def limits(self, obs: Observation, tick_s: float, bound_mps: float | None = None) -> FailsafeLimits:
        """The test's numbers for ``obs``: the larger of the floor and ``bound_mps``, the tick the
        command is held, the observation's body radius and braking limit."""
        bound = max(self.floor_mps, 0.0 if bound_mps is None else float(bound_mps))
        tick = float(tick_s) if tick_s > 0.0 else self.params.dt_s
        brake = None if obs.brake_mps2 is None else float(obs.brake_mps2)
        key = (bound, tick, float(obs.robot_radius_m), math.nan if brake is None else brake)
        if self._limits is None or self._limits_key != key:
            base = FailsafeLimits.from_params(self.params, self.v_max_mps, float(obs.robot_radius_m), brake)
            self._limits = dataclasses.replace(base, speed_bound_mps=bound, tick_s=tick)
            self._limits_key = key
        return self._limits

    def _clearance_of(self, obs: Observation) -> MapClearance:
        occupied = np.asarray(obs.static_occupied, dtype=bool)
        key: tuple[object, ...] = (obs.grid, occupied.shape, hash(np.packbits(occupied).tobytes()))
        if self._clearance is None or self._clearance_key != key:
            self._clearance = MapClearance.of(obs)
            self._clearance_key = key
        return self._clearance

    def field(self, obs: Observation, limits: FailsafeLimits) -> TravelTimeField:
        """The travel-time field of ``obs`` with the gate's own emergence memory."""
        if self.stored is not None and obs.time_s < self.stored.start_time_s:
            self.reset()  # time went back: a new episode
        emerged = self.memory.update(obs.time_s, obs.tracks, self.params.failsafe_emerged_hold_s)
        self.last_field = travel_time_field(obs, limits, emerged)
        return self.last_field

    def _braking(self, command: Command, robot: RobotState, limits: FailsafeLimits, time_s: float) -> bool:
        """Whether ``command`` slows the robot at least as the braking law does."""
        v_c, v_r = command.v_mps, robot.v_mps
        if abs(v_c) < 1e-9:
            return True
        if v_c * v_r < 0.0:
            return False
        if abs(v_c) <= abs(v_r) - BRAKING_FRACTION * limits.motion.a_brake_mps2 * limits.tick_s:
            return True
        if self.stored is not None:
            along = self.stored.command_at(time_s, limits.tick_s)
            return abs(v_c) <= abs(along.v_mps) + 1e-6
        return False

    def contingency_command(self, obs: Observation, tick_s: float) -> Command:
        """The stored contingency's twist at ``obs.time_s``, and at least braking at the limit from
        the robot's speed now (after a stop the robot may be slower than the contingency says);
        braking at the limit with none stored. A stop once that reaches rest."""
        robot = obs.robot
        limits = self.limits(obs, tick_s)
        v = max(0.0, abs(robot.v_mps) - limits.motion.a_brake_mps2 * limits.tick_s)
        dw = limits.motion.omega_acc_max_radps2 * limits.tick_s
        w = robot.omega_radps
        w = max(0.0, w - dw) if w >= 0.0 else min(0.0, w + dw)
        if self.stored is not None and obs.time_s >= self.stored.start_time_s:
            along = self.stored.command_at(obs.time_s, limits.tick_s)
            v = min(v, abs(along.v_mps)) if along.v_mps * robot.v_mps > 0.0 else 0.0
            w = along.omega_radps
        return Command(math.copysign(v, robot.v_mps), w) if v > REST_MPS else Command.stop()

    def gate(
        self, obs: Observation, command: Command, tick_s: float, bound_mps: float | None = None, steer: bool = True
    ) -> GateOutcome:
        """Apply the fail-safe test to ``command`` held for ``tick_s`` from ``obs``'s robot state.

        Args:
            obs: the tick's observation (map, visibility, tracks, robot state and radius).
            command: the twist decided so far (after the governor's other layers).
            tick_s: how long it stays in force [s].
            bound_mps: the planner's hidden speed bound, when it has one (raises the floor only).
            steer: a command refused only for a wall may be steered (the governor's planner
                commands; teleop is only slowed: its operator steers).
        """
        limits = self.limits(obs, tick_s, bound_mps)
        field = self.field(obs, limits)
        robot = obs.robot
        levels = CLIP_LEVELS
        library = PrimitiveLibrary(
            (command.v_mps * levels)[:, None], (command.omega_radps * levels)[:, None], 1, limits.tick_s
        )
        states = rollout(library, robot, limits.motion, 1)
        paths = contingency_paths(states[:, 0], states[:, 1], limits)
        verdict = check_paths(field, paths, self._clearance_of(obs), limits)
        v_bound = speed_bound_mps(field, robot, limits)
        margin = np.minimum(verdict.margin_s, field.cap_s)
        margin = np.where(np.isfinite(verdict.margin_s), margin, math.inf)

        def store(index: int) -> None:
            stop = int(paths.stop[index, 0])
            self.stored = Contingency(obs.time_s, paths.t_s[: stop + 1].copy(), paths.states[index, 0, : stop + 1].copy())

        if verdict.admissible[0]:
            store(0)
            return GateOutcome(command, True, False, False, False, float(margin[0]), v_bound)
        if self._braking(command, robot, limits, obs.time_s):
            return GateOutcome(command, False, False, False, True, float(margin[0]), v_bound)
        if steer and check_paths(field, paths, MapClearance.none(), limits).admissible[0]:
            steered = self._steer(obs, command, field, limits)
            if steered is not None:
                sent, contingency, steer_margin = steered
                self.stored = contingency
                reason = f"fail-safe steer {sent.omega_radps:+.2f} rad/s off a wall (asked {command.omega_radps:+.2f})"
                return GateOutcome(sent, False, True, False, False, steer_margin, v_bound, reason, steered=True)
        passing = np.flatnonzero(verdict.admissible[1:]) + 1
        if passing.size:
            k = int(passing[0])
            store(k)
            clipped = Command(float(command.v_mps * levels[k]), float(command.omega_radps * levels[k]))
            reason = f"fail-safe clip {abs(clipped.v_mps):.2f} m/s (bound {v_bound:.2f} m/s)"
            return GateOutcome(clipped, False, True, False, False, float(margin[k]), v_bound, reason)
        along = self.contingency_command(obs, limits.tick_s)
        reason = "fail-safe: nothing admissible, running the stored contingency"
        return GateOutcome(along, False, True, True, False, math.nan, v_bound, reason)


    def _steer(
        self, obs: Observation, command: Command, field: TravelTimeField, limits: FailsafeLimits
    ) -> tuple[Command, Contingency, float] | None:
        """The commanded speed with the admissible turn rate nearest the commanded one (None: none
        passes): the stored contingency's turn rate now, and the robot's plus ``STEER_LEVELS`` of
        a tick's reach, within the turn-rate limit; each under the whole test."""
        robot = obs.robot
        reach = limits.motion.omega_acc_max_radps2 * limits.tick_s
        top = limits.motion.omega_max_radps
        omegas = np.clip(robot.omega_radps + STEER_LEVELS * reach, -top, top)
        if self.stored is not None and obs.time_s >= self.stored.start_time_s:
            omegas = np.append(omegas, self.stored.command_at(obs.time_s, limits.tick_s).omega_radps)
        library = PrimitiveLibrary(np.full((len(omegas), 1), command.v_mps), omegas[:, None], 1, limits.tick_s)
        states = rollout(library, robot, limits.motion, 1)
        paths = contingency_paths(states[:, 0], states[:, 1], limits)
        verdict = check_paths(field, paths, self._clearance_of(obs), limits)
        passing = np.flatnonzero(verdict.admissible)
        if passing.size == 0:
            return None
        k = int(passing[np.argmin(np.abs(omegas[passing] - command.omega_radps))])
        stop = int(paths.stop[k, 0])
        contingency = Contingency(obs.time_s, paths.t_s[: stop + 1].copy(), paths.states[k, 0, : stop + 1].copy())
        margin = float(verdict.margin_s[k])
        margin = min(margin, field.cap_s) if math.isfinite(margin) else math.inf
        return Command(float(command.v_mps), float(omegas[k])), contingency, margin


def warm_up() -> None:
    """Compile (or load from numba's cache) the test's loops now, not in the first governed tick
    (a first tick that takes a second would also let the acceleration limit jump a second's worth)."""
    fast_failsafe.warm_up()
    limits = FailsafeLimits.from_params(PlannerParams(), 1.0, 0.3)
    rollout(PrimitiveLibrary(np.ones((1, 1)), np.zeros((1, 1)), 1, 0.1), RobotState(0.0, 0.0, 0.0), limits.motion, 1)


def admitted(plan: PlanResult) -> bool:
    """Whether the planner's own fail-safe admitted ``plan`` (its test ran and it is not running
    its stored contingency)."""
    return plan.failsafe is not None and not plan.failsafe.running_contingency


def hidden_speed_bound(params: object) -> float | None:
    """The planner's ``hidden_speed_bound_mps`` when it has ``PlannerParams`` with the test on."""
    if isinstance(params, PlannerParams) and params.failsafe:
        return float(params.hidden_speed_bound_mps)
    return None
