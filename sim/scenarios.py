"""Named scenarios: frozen descriptions of a hallway, its crowd and the robot's task.

The hallway trials of Sharma & How ("Look Before You Leap", §V) put a fast
robot behind a human walking its way in a 25, 50 or 100 m hallway with people
walking both ways at a trial-wide speed (0 to 3.5 m/s); the goal is the far
end. The laned trial has everyone moving the same way in lanes at varying
speeds. The ``demo-*`` scenarios replay the hardware experiments with the
1 m/s robot: following a walker, passing one who slows down unexpectedly, and
postponing a pass while an unseen walker comes down the passing lane.

``make_scenario`` validates every parameter and raises ``ScenarioError`` (a
``ValueError``) naming the bad one; nothing is random until a backend builds
the scenario with its seed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sim.robot import PROFILES
from sim.world import Area, Box

if TYPE_CHECKING:
    from sim.replay import ReplayScene

SCENARIOS: tuple[str, ...] = (
    "hallway-25",
    "hallway-50",
    "hallway-100",
    "laned",
    "overtake",
    "demo-follow",
    "demo-pass-slowing",
    "demo-oncoming",
    "occluded-oncoming",
    "doorways",
    "crossing",
    "blind-corner",
    "emerge-door",
    "emerge-cross",
    "emerge-bend",
    "emerge-shadow",
)

#: Who moves the simulated people (``Scenario.crowd_model``).
CROWD_MODELS: tuple[str, ...] = ("social-force", "jupedsim")
#: Highest trial-wide human speed accepted [m/s] (the paper sweeps 0 to 3.5).
MAX_HUMAN_SPEED_MPS = 3.5
#: Widest hallway accepted [m].
MAX_WIDTH_M = 20.0
#: Default human body radius [m].
HUMAN_RADIUS_M = 0.25
#: Robot start x [m] and its goal's distance from the far end [m].
ROBOT_START_X_M = 2.0
GOAL_MARGIN_M = 1.0
#: A far-end goal counts as reached on crossing the finish line this far before it
#: [m]: the robot is sent to the end of the hallway and crosses the line at speed,
#: with room to brake before the end wall, so braking (and people catching up with a
#: robot that slows to stop at its goal) does not enter the time to goal.
FINISH_BEFORE_GOAL_M = 2.5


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


@dataclass(frozen=True)
class Scenario:
    """A frozen scenario description; ``SimBackend`` turns it into a world.

    Attributes:
        name: scenario name (one of ``SCENARIOS``).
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
        crowd_model: who moves the people (``CROWD_MODELS``): ``social-force``, the
            built-in crowd (``sim.crowd``), or ``jupedsim``, JuPedSim's collision-free
            speed model with the robot as an obstacle agent (``sim.jupedsim_crowd``).
        replay: recorded people replayed instead of a simulated crowd
            (``sim.replay``; None: the crowd above).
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


@dataclass(frozen=True)
class _Template:
    length_m: float
    human_speed_mps: float
    density: float
    profile: str = "default"
    laned: bool = False
    needs_crowd: bool = False
    lead_gap_m: float = 2.0


_TEMPLATES: dict[str, _Template] = {
    "hallway-25": _Template(25.0, 1.0, 2.0),
    "hallway-50": _Template(50.0, 1.0, 2.0),
    "hallway-100": _Template(100.0, 1.0, 2.0),
    "laned": _Template(50.0, 1.0, 3.0, laned=True, needs_crowd=True),
    "overtake": _Template(25.0, 0.5, 0.0),
    "demo-follow": _Template(25.0, 0.8, 1.0, profile="hardware", needs_crowd=True),
    "demo-pass-slowing": _Template(25.0, 0.8, 0.0, profile="hardware"),
    "demo-oncoming": _Template(25.0, 0.4, 0.0, profile="hardware", lead_gap_m=1.5),
}


def _check(name: str, value: float | None, *, minimum: float, strict: bool = False, maximum: float | None = None) -> None:
    if value is None:
        return
    ok = value > minimum if strict else value >= minimum
    if not (ok and (maximum is None or value <= maximum)):
        rel = ">" if strict else ">="
        rng = f"{rel} {minimum:g}" + (f" and <= {maximum:g}" if maximum is not None else "")
        raise ScenarioError(f"{name} must be {rng}, got {value:g}")


def make_scenario(
    name: str,
    *,
    seed: int = 0,
    human_speed: float | None = None,
    width_m: float | None = None,
    density: float | None = None,
    humans: int | None = None,
    hold_m: float | None = None,
) -> Scenario:
    """Describe the scenario ``name`` with optional overrides.

    Args:
        name: one of ``SCENARIOS``.
        seed: seed of the random crowd.
        human_speed: trial-wide human speed [m/s] in [0, 3.5] (None: the scenario's default).
        width_m: hallway width [m]; must fit the robot with a margin, at most 20 (None: 3.0).
        density: random crowd humans per 10 m (None: the scenario's default).
        humans: exact number of random crowd humans (overrides ``density``).
        hold_m: the forced-emergence scenes' hold distance [m] in (0, 50]
            (``sim.emergence``; None: their default); refused for other scenes.

    Raises:
        ScenarioError: unknown name (message lists the valid ones) or a bad
            parameter (message names it).
    """
    from sim import emergence, layouts  # the scenes with hidden people build on this module

    if name not in _TEMPLATES and name not in layouts.LAYOUTS and name not in emergence.EMERGENCE_SCENES:
        raise ScenarioError(f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIOS)}")
    t = _TEMPLATES.get(name, _Template(0.0, 0.0, 0.0))
    if not (isinstance(seed, int | np.integer) and seed >= 0):
        raise ScenarioError(f"seed must be an integer >= 0, got {seed!r}")
    _check("width_m", width_m, minimum=0.0, maximum=MAX_WIDTH_M)
    _check("human_speed", human_speed, minimum=0.0, maximum=MAX_HUMAN_SPEED_MPS)
    _check("density", density, minimum=0.0, maximum=20.0)
    if humans is not None and humans < 0:
        raise ScenarioError(f"humans must be >= 0, got {humans}")
    _check("hold_m", hold_m, minimum=0.0, strict=True, maximum=50.0)
    if hold_m is not None and name not in emergence.EMERGENCE_SCENES:
        raise ScenarioError(f"hold_m applies to the forced-emergence scenes only ({', '.join(emergence.EMERGENCE_SCENES)})")
    robot_radius = PROFILES[t.profile].radius_m
    min_width = 2 * robot_radius + 0.1
    if width_m is not None and not width_m >= min_width:
        raise ScenarioError(
            f"width_m must be >= {min_width:g} m (the robot is {2 * robot_radius:g} m wide), got {width_m:g}"
        )
    if name in layouts.LAYOUTS:
        return layouts.make_layout_scenario(name, int(seed), human_speed, width_m, density, humans)
    if name in emergence.EMERGENCE_SCENES:
        return emergence.make_emergence_scenario(name, int(seed), human_speed, width_m, density, humans, hold_m)
    width = 3.0 if width_m is None else float(width_m)
    speed = t.human_speed_mps if human_speed is None else float(human_speed)
    dens = t.density if density is None else float(density)
    crowd = round(dens * t.length_m / 10.0) if humans is None else int(humans)
    if t.needs_crowd and crowd == 0:
        which = "humans" if humans is not None else "density"
        raise ScenarioError(f"{which} must be > 0 for scenario {name!r}, which needs a crowd")

    half = 0.5 * width
    margin = robot_radius + 0.05
    lane_right = max(-0.25 * width, -half + margin)
    if t.laned:
        n_lanes = max(2, int(width // 0.9))
        spacing = width / n_lanes
        lanes = tuple(-half + spacing * (k + 0.5) for k in range(n_lanes))
        # Slowest lane on the right (low y), as on a road.
        factors = tuple(0.5 + k / (n_lanes - 1) for k in range(n_lanes))
        robot_y = lanes[0]
        lane_gain = 2.0
        two_way = False
    else:
        lanes, factors = (), ()
        robot_y = lane_right
        lane_gain = 0.8
        two_way = True
    robot_y = max(robot_y, -half + margin)
    lead_speed = speed * (factors[0] if factors else 1.0)
    lead = HumanSpec(
        x_m=ROBOT_START_X_M + t.lead_gap_m,
        y_m=robot_y,
        direction=1,
        speed_mps=lead_speed,
        lane_y_m=robot_y,
        role="lead",
    )
    if name == "demo-pass-slowing":
        lead = HumanSpec(lead.x_m, lead.y_m, 1, lead_speed, lead.lane_y_m, slow_at_s=6.0, slow_to_mps=0.25 * lead_speed, role="lead")
    placed: list[HumanSpec] = [lead]
    if name == "demo-oncoming":
        y_on = min(0.25 * width, half - HUMAN_RADIUS_M - 0.05)
        placed.append(HumanSpec(x_m=14.0, y_m=y_on, direction=-1, speed_mps=0.8, lane_y_m=y_on, role="oncoming"))

    v_max = PROFILES[t.profile].v_max_mps
    slowest = min(max(lead_speed, 0.3), v_max)
    max_time = round(2.0 * t.length_m / slowest + 20.0, 1)
    return Scenario(
        name=name,
        seed=int(seed),
        length_m=t.length_m,
        width_m=width,
        human_speed_mps=speed,
        density=dens,
        crowd_humans=crowd,
        two_way=two_way,
        lanes_y_m=lanes,
        lane_speed_factors=factors,
        lane_gain_per_m=lane_gain,
        placed=tuple(placed),
        profile=t.profile,
        robot_start=(ROBOT_START_X_M, robot_y, 0.0),
        goal_xy=(t.length_m - GOAL_MARGIN_M, robot_y),
        max_time_s=max_time,
    )


def with_crowd_model(scenario: Scenario, crowd_model: str) -> Scenario:
    """``scenario`` with its people moved by ``crowd_model`` (one of ``CROWD_MODELS``).

    Raises:
        ScenarioError: an unknown model, or one that cannot run the scenario
            (``sim.jupedsim_crowd.check_scenario``: JuPedSim not installed, held or
            oblivious walkers, a replayed recording).
    """
    if crowd_model not in CROWD_MODELS:
        raise ScenarioError(f"unknown crowd model {crowd_model!r}; valid: {', '.join(CROWD_MODELS)}")
    if crowd_model == scenario.crowd_model:
        return scenario
    scenario = dataclasses.replace(scenario, crowd_model=crowd_model)
    if crowd_model == "jupedsim":
        from sim.jupedsim_crowd import check_scenario

        check_scenario(scenario)
    return scenario
