"""``panic_dodges``: rear-end panic measured by cause, with a counterfactual re-plan.

A *dodge* is a tick whose command makes the robot, one tick later,

- move across the route tangent faster than ``DODGE_LATERAL_MPS``, or
- slow down harder than ``DODGE_BRAKE_MPS2`` while no seen human is ahead
  of it (along the tangent, within ``AHEAD_LATERAL_M`` of its line) within
  its stopping distance ``v^2 / (2 DODGE_BRAKE_MPS2) + PERSONAL_SPACE_M``,
  nor the route's end within that distance plus ``GOAL_MARGIN_M``.

The command's effect is found by stepping a copy of the simulated robot
(``SimRobot`` is deterministic), so the real robot is not touched.
Contiguous dodge ticks form one *dodge episode*, judged once. A swerve builds
up over several ticks under the robot's acceleration limits before its speed
across the tangent passes the threshold, so a swerve is judged from its
*onset*: the first tick of the run of ticks over which that speed has been
rising (by more than ``RISE_MPS`` per tick) up to the dodge; a braking dodge
is judged at its own tick. The world and planner are deep-copied at each
onset (a few ms). The dodge episode is *panic* when

(a) the copy of the planner, with ``drop_rear_samples`` set (the rear
    tracks' prediction samples dropped, the tracks kept so their laser hits
    stay explained), re-plans the onset's observation to a command that is
    no dodge and does not start a swerve (speed across the tangent not
    rising), and
(b) the copy of the simulator, driven closed-loop by that planner copy for
    ``FORK_S``, sees no contact (human or wall) and no robot-caused
    personal-space entry: a human's gap falls below ``PERSONAL_SPACE_M`` (it
    was not below it when the fork started) while the robot's velocity
    towards that human exceeds the human's velocity towards the robot.

Only dodge episodes re-plan and fork, so an episode without dodges costs one
robot-copy step per tick plus the onset copies. The real planner and
simulator are never mutated (tests check the episode is identical with the
meter on and off).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.state import Command, Observation, Planner
from sim.backend import SimBackend
from sim.metrics import DODGE_LATERAL_MPS, PERSONAL_SPACE_M

#: Braking harder than this with no human ahead is a dodge [m/s^2].
DODGE_BRAKE_MPS2 = 1.0
#: Braking this close (plus the stopping distance) to the route's end is for the goal [m].
GOAL_MARGIN_M = 2.0
#: A growth of the speed across the tangent above this over one tick starts a swerve [m/s].
RISE_MPS = 1e-3
#: How long the fork drives the re-planned copy [s].
FORK_S = 3.0
#: A seen human counts as "ahead" within this lateral distance of the robot's line [m].
AHEAD_LATERAL_M = 1.5


def measures_panic(planner: Any) -> bool:
    """Whether ``planner`` predicts humans and can drop the rear ones (the peek-pass family)."""
    return hasattr(planner, "drop_rear_samples")


@dataclass(frozen=True)
class TickMotion:
    """What one command does to the robot over one tick.

    Attributes:
        lateral_before_mps: speed across the route tangent now [m/s].
        lateral_after_mps: the same after the tick [m/s].
        hard_brake: it slows harder than ``DODGE_BRAKE_MPS2`` with no seen human ahead
            within stopping distance and the route's end not near.
    """

    lateral_before_mps: float
    lateral_after_mps: float
    hard_brake: bool

    @property
    def dodge(self) -> bool:
        """A dodge tick (module docstring)."""
        return self.lateral_after_mps > DODGE_LATERAL_MPS or self.hard_brake

    @property
    def rising(self) -> bool:
        """The speed across the tangent grows by more than ``RISE_MPS`` over the tick."""
        return self.lateral_after_mps > self.lateral_before_mps + RISE_MPS


def tick_motion(backend: SimBackend, obs: Observation, command: Command, dt_s: float) -> TickMotion:
    """Step a copy of the backend's robot under ``command`` for ``dt_s`` (the real robot is untouched)."""
    robot = copy.deepcopy(backend.robot)
    here = robot.position_W
    tangent = backend.route.locate(here).tangent
    normal = np.array([-tangent[1], tangent[0]])
    before = abs(float(robot.velocity_W @ normal))
    v0 = robot.state.v_mps
    robot.set_command(command)
    steps = max(1, int(np.ceil(dt_s / backend.physics_dt_s - 1e-9)))
    for _ in range(steps):
        robot.step(dt_s / steps)
    after = abs(float(robot.velocity_W @ normal))
    return TickMotion(before, after, (v0 - robot.state.v_mps) / dt_s > DODGE_BRAKE_MPS2 and not _braking_explained(backend, obs, v0))


def _braking_explained(backend: SimBackend, obs: Observation, v0_mps: float) -> bool:
    """A seen human ahead within stopping distance, or the route's end near."""
    here = obs.robot.position_W
    tangent = backend.route.locate(here).tangent
    normal = np.array([-tangent[1], tangent[0]])
    stop_m = v0_mps * v0_mps / (2.0 * DODGE_BRAKE_MPS2) + PERSONAL_SPACE_M
    if backend.route.length_m - backend.route.locate(here).along_m <= stop_m + GOAL_MARGIN_M:
        return True
    for t in obs.tracks:
        rel = t.position_W - here
        along = float(rel @ tangent)
        gap = along - t.radius_m - obs.robot_radius_m
        if along > 0 and abs(float(rel @ normal)) < AHEAD_LATERAL_M and gap <= stop_m:
            return True
    return False


@dataclass(frozen=True)
class _Snapshot:
    """A tick's world and planner, copied after ``observe`` and before ``send``."""

    backend: SimBackend
    planner: Planner
    obs: Observation


class PanicMeter:
    """Counts ``panic_dodges`` over one episode; call ``tick`` after each plan, before ``send``.

    Args:
        dt_s: control period [s].
        fork_s: closed-loop horizon of the fork [s].

    Attributes:
        dodges: dodge episodes seen.
        panic_dodges: those judged panic.
    """

    def __init__(self, dt_s: float, fork_s: float = FORK_S) -> None:
        self.dt_s = dt_s
        self.fork_s = fork_s
        self.dodges = 0
        self.panic_dodges = 0
        self._dodging = False
        self._rising = False
        self._onset: _Snapshot | None = None

    def tick(self, backend: SimBackend, planner: Planner, obs: Observation, command: Command) -> None:
        """Fold in one tick: ``obs`` was observed from ``backend`` and planned to ``command``."""
        motion = tick_motion(backend, obs, command, self.dt_s)
        if motion.rising and not self._rising:
            self._onset = _Snapshot(copy.deepcopy(backend), copy.deepcopy(planner), obs)
        elif not motion.rising and not motion.dodge:
            self._onset = None
        self._rising = motion.rising
        if motion.dodge and not self._dodging:
            self.dodges += 1
            start = self._onset
            if start is None or motion.hard_brake:
                start = _Snapshot(copy.deepcopy(backend), copy.deepcopy(planner), obs)
            if self._is_panic(start):
                self.panic_dodges += 1
        self._dodging = motion.dodge

    def _is_panic(self, start: _Snapshot) -> bool:
        """Re-plan ``start`` without the rear samples and drive a fork of it (module docstring)."""
        twin = start.planner
        twin.drop_rear_samples = True  # type: ignore[attr-defined]
        command = twin.plan(start.obs).command
        motion = tick_motion(start.backend, start.obs, command, self.dt_s)
        if motion.dodge or motion.rising:
            return False
        return self._fork_is_safe(start.backend, twin, command)

    def _fork_is_safe(self, fork: SimBackend, twin: Planner, command: Command) -> bool:
        """Drive ``fork`` with ``twin`` for ``fork_s``: no contact and no robot-caused personal-space entry."""
        m = fork._metrics
        contacts = m.collisions_human + m.collisions_wall
        inside = set(_ids_in_personal_space(fork)[0])
        for _ in range(int(round(self.fork_s / self.dt_s))):
            fork.send(command)
            fork.advance(self.dt_s)
            if m.collisions_human + m.collisions_wall > contacts:
                return False
            now, caused = _ids_in_personal_space(fork)
            if any(c and i not in inside for i, c in zip(now, caused, strict=True)):
                return False
            inside = set(now)
            if fork.done:
                return True
            command = twin.plan(fork.observe()).command
        return True


def _ids_in_personal_space(backend: SimBackend) -> tuple[list[int], list[bool]]:
    """Ids of humans inside the robot's personal-space gap, and whether the robot closes in faster than they do."""
    xy = backend.humans_W
    if not len(xy):
        return [], []
    robot_xy = backend.robot.position_W
    robot_vel = backend.robot.velocity_W
    rel = xy - robot_xy
    dist = np.hypot(rel[:, 0], rel[:, 1])
    gap = dist - backend.human_radii_m - backend.profile.radius_m
    unit = rel / np.maximum(dist, 1e-9)[:, None]
    robot_in = unit @ robot_vel
    human_in = -np.einsum("ij,ij->i", unit, backend.human_velocities_W)
    inside = gap < PERSONAL_SPACE_M
    ids = backend.human_ids
    return [int(i) for i in ids[inside]], [bool(c) for c in (robot_in > human_in)[inside]]
