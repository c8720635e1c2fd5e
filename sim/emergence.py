"""Forced-emergence scenes: one oblivious walker steps out of unseen space as the robot comes near.

The scenes of ``sim.layouts`` draw their hidden walkers' timing from the seed,
so whether one steps out in front of the robot is left to chance. These scenes
force it (issue 30, after the forced-emergence benchmark of OcclusionCBF, Kim
et al. 2026): a single walker who never notices the robot (``HumanSpec.oblivious``)
stands hidden at its first route point and steps out, at the walker speed, when
the robot's centre comes within the **hold distance** of the hazard it waits
behind (``HumanSpec.hold_until_within_m`` measured from ``hold_from_xy``). A
sweep over hold distances then passes through the releases a robot can stop
for and the ones it cannot.

- ``emerge-door``: a door on the robot's side (right, -y) of a 30 m hallway at
  x = 15 m into a 4 x 3 m room; the walker waits in the room beside the door,
  behind the wall, steps out through the door and crosses the hallway, then
  walks back along the far lane. Hold distance from the door's centre on the wall.
- ``emerge-cross``: a cross corridor at x = 15 m; the walker waits in the
  robot's-side arm just behind the near corner and crosses the main hallway
  into the far arm. Hold distance from the near corner.
- ``emerge-bend``: an L-bend (the ``blind-corner`` geometry); the walker waits in
  the leg behind the inner corner, comes round it and walks down the main
  hallway's centre line towards the robot. Hold distance from the centre of
  the leg's mouth (the robot's path passes 0.75 m from it); below about 3 m
  the robot has seen the walker standing before it is released.
- ``emerge-shadow``: a slow walker (0.6 m/s, an ordinary social-force walker)
  3 m ahead in the robot's lane; the oncoming walker waits straight ahead in
  that lane at x = 14 m, in the slow walker's shadow for as long as the robot
  stays behind it, and once released steps diagonally into the passing lane and
  walks towards the robot. Hold distance from the walker itself. A robot that
  pulls out to pass leaves the shadow and may see it standing before its
  release (``released_hidden`` in the metrics says which episodes did).

The walker speed is ``make_scenario``'s ``human_speed`` (default
``EMERGE_SPEED_MPS``, the planner's ``human_top_speed_mps``); the hold distance
is its ``hold_m`` (default ``DEFAULT_HOLD_M``). The seed moves the robot's start
up to 1 m along the hallway (``(seed, 30)``), so seeds meet the release at
different phases of the robot's run-up; it also seeds the sensor noise and any
random crowd (``density``, none by default).
"""

from __future__ import annotations

import numpy as np

from sim.layouts import hidden_people_scene
from sim.robot import PROFILES
from sim.scene import ROBOT_START_X_M, HumanSpec, Scenario
from sim.world import Area

EMERGENCE_SCENES: tuple[str, ...] = ("emerge-door", "emerge-cross", "emerge-bend", "emerge-shadow")

#: Default walker speed [m/s]: the planner's ``human_top_speed_mps`` (``planner.config.PlannerParams``).
EMERGE_SPEED_MPS = 1.5
#: Default hold distance [m].
DEFAULT_HOLD_M = 4.0
#: Speed of the slow walker of ``emerge-shadow`` [m/s], and where the oncoming walker waits [m].
SHADOW_LEAD_MPS = 0.6
SHADOW_WAIT_X_M = 14.0
#: Where the hazard stands along the main hallway [m] (door, cross corridor).
HAZARD_X_M = 15.0
#: Door opening width, wall thickness and room size of ``emerge-door`` [m].
DOOR_WIDTH_M = 1.0
ROOM_WALL_M = 0.2
ROOM_WIDTH_M = 4.0
ROOM_DEPTH_M = 3.0
#: Arm length of the cross corridor [m]; leg length of the bend [m].
CROSS_ARM_M = 8.0
LEG_M = 15.0
#: Largest shift of the robot's start along the hallway drawn from the seed [m].
START_JITTER_M = 1.0


def _walker(route: tuple[tuple[float, float], ...], speed: float, hold_m: float,
            hold_from: tuple[float, float] | None, role: str = "emerging") -> HumanSpec:
    x0, y0 = route[0]
    direction = 1 if route[-1][0] >= x0 else -1
    return HumanSpec(x0, y0, direction, speed, y0, role=role, route=route, oblivious=True,
                     hold_until_within_m=hold_m, hold_from_xy=hold_from)


def make_emergence_scenario(
    name: str,
    seed: int,
    human_speed: float | None,
    width_m: float | None,
    density: float | None,
    humans: int | None,
    hold_m: float | None,
) -> Scenario:
    """Describe one of ``EMERGENCE_SCENES`` (arguments already validated by ``sim.scenarios.make_scenario``)."""
    rng = np.random.default_rng((seed, 30))
    width = 3.0 if width_m is None else float(width_m)
    half = 0.5 * width
    robot_r = PROFILES["default"].radius_m
    y_robot = max(-0.25 * width, -half + robot_r + 0.05)
    y_left = -y_robot
    start = (ROBOT_START_X_M + float(rng.uniform(0.0, START_JITTER_M)), y_robot, 0.0)
    speed = EMERGE_SPEED_MPS if human_speed is None else float(human_speed)
    hold = DEFAULT_HOLD_M if hold_m is None else float(hold_m)
    areas: list[Area] = []
    placed: list[HumanSpec] = []
    route: tuple[tuple[float, float], ...]
    robot_route: tuple[tuple[float, float], ...]
    open_ends = (True, True)
    xh = HAZARD_X_M
    if name == "emerge-door":
        length = 30.0
        door_in = -(half + ROOM_WALL_M)
        areas.append(Area(xh - 0.5 * DOOR_WIDTH_M, door_in, xh + 0.5 * DOOR_WIDTH_M, -half, "door"))
        areas.append(Area(xh - 0.5 * ROOM_WIDTH_M, door_in - ROOM_DEPTH_M, xh + 0.5 * ROOM_WIDTH_M, door_in, "room"))
        # Beside the door, behind the wall on the robot's side of it: no ray reaches it from the hallway
        # until the robot is nearly at the door.
        wait = (xh - 1.0, door_in - 0.4)
        route = (wait, (xh, door_in - 0.2), (xh, y_left), (-1.0, y_left))
        placed.append(_walker(route, speed, hold, (xh, -half)))
        robot_route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = 40.0
    elif name == "emerge-cross":
        length = 30.0
        x0, x1 = xh - 0.5 * width, xh + 0.5 * width
        areas.append(Area(x0, half, x1, half + CROSS_ARM_M, "corridor"))
        areas.append(Area(x0, -half - CROSS_ARM_M, x1, -half, "corridor"))
        x_walk = x0 + 0.5
        route = ((x_walk, -half - 1.0), (x_walk, half + CROSS_ARM_M - 0.3))
        placed.append(_walker(route, speed, hold, (x0, -half)))
        robot_route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = 40.0
    elif name == "emerge-bend":
        length = 20.0
        open_ends = (True, False)
        areas.append(Area(length - width, half, length, half + LEG_M, "leg"))
        x_leg = length - 0.25 * width
        robot_route = ((start[0], start[1]), (x_leg, y_robot), (x_leg, half + LEG_M - 2.0))
        x_in = length - width
        # Close along the leg's inner wall: hidden behind the inner corner until the robot is about 3 m from
        # the leg's mouth.
        x_walk = x_in + 0.35
        route = ((x_walk, half + 2.5), (x_walk, 0.0), (-1.0, 0.0))
        placed.append(_walker(route, speed, hold, (length - 0.5 * width, half)))
        max_time = 40.0
    elif name == "emerge-shadow":
        length = 40.0
        placed.append(HumanSpec(start[0] + 3.0, y_robot, 1, SHADOW_LEAD_MPS, y_robot, role="lead"))
        # Straight ahead in the robot's lane, in the slow walker's shadow for as long as the robot is behind it;
        # released, it steps diagonally into the passing lane and walks towards the robot.
        x_s = SHADOW_WAIT_X_M
        route = ((x_s, y_robot), (x_s - 1.5, y_left), (-1.0, y_left))
        placed.append(_walker(route, speed, hold, None, role="hidden-oncoming"))
        robot_route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = 60.0
    else:  # pragma: no cover - make_scenario checks the name
        raise KeyError(name)
    dens = 0.0 if density is None else float(density)
    crowd = round(dens * length / 10.0) if humans is None else int(humans)
    return hidden_people_scene(
        name, seed, length, width, speed, dens, crowd, tuple(placed), start, robot_route, max_time, tuple(areas),
        open_ends, 0.15 if crowd else 0.0, (1, 2) if crowd else (),
    )
