"""The types a scenario is made of: ``Scenario``, the people it places and the recording it replays.

``sim.scenarios`` names and validates the scenarios, ``sim.layouts`` and
``sim.emergence`` describe the scenes with hidden people, ``sim.replay`` reads
recorded crowds: all of them build these frozen descriptions, which import no
other module of the simulator's scenes (so none of them imports another in a
circle). ``sim.populate`` and ``sim.backend`` turn a ``Scenario`` into a world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.field import AnnotatedField
from sim.world import Area, Box

#: Default human body radius [m].
HUMAN_RADIUS_M = 0.25
#: Robot start x [m].
ROBOT_START_X_M = 2.0


class ScenarioError(ValueError):
    """An unknown scenario name or an invalid scenario parameter."""


@dataclass(frozen=True)
class HumanSpec:
    """A human placed by the scenario (not drawn at random).

    Attributes:
        x_m, y_m: start position [m].
        direction: +1 walks to +x, -1 to -x.
        speed_mps: desired speed [m/s].
        lane_y_m: lane centre they drift to [m].
        slow_at_s: time at which they slow down [s], or None.
        slow_to_mps: their desired speed from ``slow_at_s`` on [m/s].
        role: ``"lead"`` (the walker ahead of the robot), ``"oncoming"``, ``"crowd"``,
            or, for walkers that come out of unseen space, ``"hidden-oncoming"``,
            ``"door"``, ``"crosser"``, ``"corner"``.
        route: waypoints ``((x, y), ...)`` [m] the human walks and then leaves
            (empty: walk the hallway along ``direction`` in a lane).
        depart_s: when a routed human appears at its route's first point [s].
        group: index of the group walking abreast it belongs to (-1: alone).
        oblivious: never reacts to the robot or anyone else: no social force, no wall
            force, no steering; walks exactly ``speed_mps`` along its route (or its
            lane direction). Only the crowd's hard projection, which keeps bodies
            from overlapping, can move it off that line.
        hold_until_within_m: stands still (hidden, if the scene puts it out of
            sight) at its first route point until the robot's centre is within this
            straight-line distance of ``hold_from_xy``, then walks its route (None:
            walks from the start).
        hold_from_xy: the point ``hold_until_within_m`` is measured from, e.g. the
            door or corner the walker waits behind (None: its first route point).
    """

    x_m: float
    y_m: float
    direction: int
    speed_mps: float
    lane_y_m: float
    slow_at_s: float | None = None
    slow_to_mps: float = 0.0
    role: str = "crowd"
    route: tuple[tuple[float, float], ...] = ()
    depart_s: float = 0.0
    group: int = -1
    oblivious: bool = False
    hold_until_within_m: float | None = None
    hold_from_xy: tuple[float, float] | None = None


@dataclass(frozen=True, eq=False)
class Track:
    """One recorded person.

    Attributes:
        ped_id: the recording's pedestrian id.
        t_s: ``(K,)`` times of their annotated frames [s], increasing.
        xy_m: ``(K, 2)`` positions at those times [m], in the recording's frame.
    """

    ped_id: int
    t_s: np.ndarray
    xy_m: np.ndarray

    @property
    def start_s(self) -> float:
        """Time of their first annotated frame [s]."""
        return float(self.t_s[0])

    @property
    def end_s(self) -> float:
        """Time of their last annotated frame [s]."""
        return float(self.t_s[-1])

    @property
    def duration_s(self) -> float:
        """How long they were tracked [s]."""
        return self.end_s - self.start_s

    @property
    def path_length_m(self) -> float:
        """Length of the polyline through their annotated positions [m]."""
        return float(np.hypot(*np.diff(self.xy_m, axis=0).T).sum()) if len(self.xy_m) > 1 else 0.0

    @property
    def displacement_m(self) -> float:
        """Straight-line distance from their first to their last position [m]."""
        return float(np.hypot(*(self.xy_m[-1] - self.xy_m[0])))


@dataclass(frozen=True, eq=False)
class ReplayScene:
    """What a plaza scenario replays: who, from when, shifted by how much.

    Attributes:
        tracks: the replayed people (the robot's person left out).
        offset_m: added to recorded positions to give world positions [m].
        start_s: recording time at the episode's start [s].
        unseen_outside: the recording's annotated field in the world frame, outside which
            the robot's sensors see nothing (protocol ``unseen-field/1``, ``sim.field``);
            None: the whole plaza is visible to them (``visible-plaza/1``).
    """

    tracks: tuple[Track, ...]
    offset_m: tuple[float, float]
    start_s: float
    unseen_outside: AnnotatedField | None = None


@dataclass(frozen=True)
class Scenario:
    """A frozen scenario description; ``SimBackend`` turns it into a world.

    Attributes:
        name: scenario name (one of ``sim.scenarios.SCENARIOS``).
        seed: seed for the random crowd and sensor noise.
        length_m, width_m: hallway size [m].
        human_speed_mps: trial-wide human speed [m/s].
        density: random crowd humans per 10 m of hallway.
        crowd_humans: number of random crowd humans (from density, or set directly).
        two_way: random crowd walks both ways (else all to +x).
        lanes_y_m: lane centres of a laned crowd (empty: keep-right two-way lanes).
        lane_speed_factors: per-lane multiple of ``human_speed_mps`` (laned only).
        lane_gain_per_m: how strongly humans hold their lane centre.
        placed: humans the scenario places itself (the lead walker etc.).
        profile: robot profile name (``default`` or ``hardware``).
        robot_start: ``(x, y, theta)`` [m, m, rad].
        goal_xy: ``(x, y)`` [m], the far end.
        max_time_s: episode time limit [s].
        obstacles: static boxes.
        areas: free space joined to the main hallway (rooms, doors, corridors, a bend's leg).
        open_ends: whether the hallway's ``x = 0`` and ``x = length_m`` ends are open.
        route_W: the robot's waypoints from start to goal (empty: start, then goal).
        robot_by_sight: humans react to the robot only once they see it (``sim.sight``).
        speed_spread: relative standard deviation of random crowd humans' speeds (0: all equal).
        group_sizes: sizes of the random crowd's groups walking abreast, drawn per
            group with equal chance (empty: everyone alone).
        rear_walkers: how walkers closing in on a slower body from behind behave
            (``sim.steering.REAR_WALKERS``: legacy, yield, or blind, the stress arm
            that never yields to the robot from behind).
        crowd_model: who moves the people (``sim.scenarios.CROWD_MODELS``): ``social-force``, the
            built-in crowd (``sim.crowd``), or ``jupedsim``, JuPedSim's collision-free
            speed model with the robot as an obstacle agent (``sim.jupedsim_crowd``).
        replay: recorded people replayed instead of a simulated crowd
            (``ReplayScene``, read by ``sim.replay``; None: the crowd above).
        goal_tolerance_m: the goal is a point reached within this distance [m]
            (None: a far-end goal, reached on its finish line; see ``sim.backend``).
        walker_speed_limit_mps: every simulated person's speed at most this
            (``sim.crowd.CrowdParams.speed_limit_mps``; None: the crowd's own cap) [m/s].
    """

    name: str
    seed: int
    length_m: float
    width_m: float
    human_speed_mps: float
    density: float
    crowd_humans: int
    two_way: bool
    lanes_y_m: tuple[float, ...]
    lane_speed_factors: tuple[float, ...]
    lane_gain_per_m: float
    placed: tuple[HumanSpec, ...]
    profile: str
    robot_start: tuple[float, float, float]
    goal_xy: tuple[float, float]
    max_time_s: float
    obstacles: tuple[Box, ...] = ()
    areas: tuple[Area, ...] = ()
    open_ends: tuple[bool, bool] = (True, True)
    route_W: tuple[tuple[float, float], ...] = ()
    robot_by_sight: bool = False
    speed_spread: float = 0.0
    group_sizes: tuple[int, ...] = ()
    rear_walkers: str = "legacy"
    crowd_model: str = "social-force"
    replay: ReplayScene | None = None
    goal_tolerance_m: float | None = None
    walker_speed_limit_mps: float | None = None

    @property
    def route(self) -> tuple[tuple[float, float], ...]:
        """The robot's waypoints from start to goal [m]."""
        if self.route_W:
            return self.route_W
        return ((self.robot_start[0], self.robot_start[1]), self.goal_xy)

    @property
    def total_humans(self) -> int:
        """Placed plus random crowd humans."""
        return len(self.placed) + self.crowd_humans
