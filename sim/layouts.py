"""The scenes with people who come out of unseen space: an occluded lane, doors, a crossing, a bend.

Sharma & How ("Look Before You Leap") name the risk a fast robot must look
for: "humans approaching from the opposite direction in the unknown space
created by a human right in front of the robot", and more generally any
unseen human in the space needed to pass. Each scenario here builds a world
(``sim.world.Area`` rectangles of free space joined to the main hallway) and
walkers on routes (``HumanSpec.route``) who are hidden from the robot until a
stated moment:

- ``occluded-oncoming``: a slow walker ahead in the robot's lane
  (``--human-speed``, default 0.6 m/s); two oncoming walkers at 1.5–2.5 m/s in
  the passing lane, in the slow walker's sensor shadow while they are farther
  than about ``lateral gap x following gap / body radius`` from the robot.
  Their start positions come from the seed: some seeds leave the lane clear.
- ``doorways``: four doors on each side of a 40 m hallway into 4 x 3 m rooms
  that no ray enters except through the door; from a seeded half of them a
  walker steps out at a seeded time, either straight across the hallway into
  the opposite room or into the hallway and along it.
- ``crossing``: a cross corridor at x = 15 m; walkers start in its arms, behind
  the corner walls, and cross the main hallway.
- ``blind-corner``: an L-bend (the main hallway closed at its far end, a leg
  going +y); walkers come down the leg and round the corner the other way.

All of them have humans react to the robot only once they see it
(``Scenario.robot_by_sight``), a per-person speed spread and groups walking
abreast in the random crowd (``--density``). Timings are drawn from a
generator seeded with ``(seed, 15)``, so a scenario is a pure function of its
arguments, like the others.
"""

from __future__ import annotations

import numpy as np

from sim.robot import PROFILES
from sim.scene import HUMAN_RADIUS_M, ROBOT_START_X_M, HumanSpec, Scenario
from sim.world import Area

LAYOUTS: tuple[str, ...] = ("occluded-oncoming", "doorways", "crossing", "blind-corner")

#: Relative standard deviation of the random crowd's speeds in these scenes.
SPEED_SPREAD = 0.15
#: Group sizes of the random crowd walking abreast (drawn with equal chance).
GROUP_SIZES: tuple[int, ...] = (1, 2, 3)
#: Centre spacing of group members walking abreast [m].
ABREAST_SPACING_M = 0.6
#: Door opening width [m], wall thickness between hallway and rooms [m], room size [m].
DOOR_WIDTH_M = 1.0
ROOM_WALL_M = 0.2
ROOM_WIDTH_M = 4.0
ROOM_DEPTH_M = 3.0
#: Door positions along the ``doorways`` hallway [m].
DOOR_X_M: tuple[float, ...] = (8.0, 16.0, 24.0, 32.0)
#: Cross corridor position [m] and arm length [m] in ``crossing``.
CROSS_X_M = 15.0
CROSS_ARM_M = 8.0
#: Length of the leg of ``blind-corner`` [m].
LEG_M = 15.0


def offset_polyline(points: tuple[tuple[float, float], ...], offset_m: float) -> tuple[tuple[float, float], ...]:
    """The polyline moved ``offset_m`` to its left (mitred corners), for walking abreast."""
    p = np.asarray(points, dtype=float)
    seg = np.diff(p, axis=0)
    t = seg / np.linalg.norm(seg, axis=1)[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    out = []
    for k in range(len(p)):
        if k == 0:
            shift = n[0]
        elif k == len(p) - 1:
            shift = n[-1]
        else:
            shift = (n[k - 1] + n[k]) / (1.0 + float(n[k - 1] @ n[k]))
        q = p[k] + offset_m * shift
        out.append((float(q[0]), float(q[1])))
    return tuple(out)


def _walker(route: tuple[tuple[float, float], ...], speed: float, role: str, depart: float = 0.0, group: int = -1) -> HumanSpec:
    x0, y0 = route[0]
    direction = 1 if route[-1][0] >= x0 else -1
    return HumanSpec(x0, y0, direction, speed, y0, role=role, route=route, depart_s=depart, group=group)


def _abreast(route: tuple[tuple[float, float], ...], size: int, speed: float, role: str, depart: float, group: int) -> list[HumanSpec]:
    offsets = (np.arange(size) - 0.5 * (size - 1)) * ABREAST_SPACING_M
    return [_walker(offset_polyline(route, float(o)), speed, role, depart, group if size > 1 else -1) for o in offsets]


def hidden_people_scene(
    name: str,
    seed: int,
    length_m: float,
    width_m: float,
    human_speed_mps: float,
    density: float,
    crowd_humans: int,
    placed: tuple[HumanSpec, ...],
    robot_start: tuple[float, float, float],
    route_W: tuple[tuple[float, float], ...],
    max_time_s: float,
    areas: tuple[Area, ...],
    open_ends: tuple[bool, bool],
    speed_spread: float,
    group_sizes: tuple[int, ...],
) -> Scenario:
    """A scene with hidden people (these layouts, ``sim.emergence``'s scenes): the robot routed to
    its route's end, people who see the robot before they react to it, a two-way random crowd."""
    return Scenario(
        name=name,
        seed=seed,
        length_m=length_m,
        width_m=width_m,
        human_speed_mps=human_speed_mps,
        density=density,
        crowd_humans=crowd_humans,
        two_way=True,
        lanes_y_m=(),
        lane_speed_factors=(),
        lane_gain_per_m=0.8,
        placed=placed,
        profile="default",
        robot_start=robot_start,
        goal_xy=route_W[-1],
        max_time_s=max_time_s,
        areas=areas,
        open_ends=open_ends,
        route_W=route_W,
        robot_by_sight=True,
        speed_spread=speed_spread,
        group_sizes=group_sizes,
    )


def make_layout_scenario(
    name: str,
    seed: int,
    human_speed: float | None,
    width_m: float | None,
    density: float | None,
    humans: int | None,
) -> Scenario:
    """Describe one of ``LAYOUTS`` (arguments already validated by ``sim.scenarios.make_scenario``)."""
    rng = np.random.default_rng((seed, 15))
    width = 3.0 if width_m is None else float(width_m)
    half = 0.5 * width
    robot_r = PROFILES["default"].radius_m
    margin = robot_r + 0.05
    y_robot = max(-0.25 * width, -half + margin)
    y_left = min(0.25 * width, half - HUMAN_RADIUS_M - 0.05)
    start = (ROBOT_START_X_M, y_robot, 0.0)
    placed: list[HumanSpec] = []
    areas: list[Area] = []
    route: tuple[tuple[float, float], ...]
    open_ends = (True, True)
    speed = 1.0 if human_speed is None else float(human_speed)
    dens = 0.0 if density is None else float(density)
    if name == "occluded-oncoming":
        length = 50.0
        lead_speed = 0.6 if human_speed is None else float(human_speed)
        speed = lead_speed
        placed.append(HumanSpec(ROBOT_START_X_M + 3.0, y_robot, 1, lead_speed, y_robot, role="lead"))
        x_on = ROBOT_START_X_M + 3.0 + float(rng.uniform(10.0, 40.0))
        for _ in range(2):
            v_on = float(rng.uniform(1.5, 2.5))
            placed.append(_walker(((min(x_on, length - 0.5), y_left), (-1.0, y_left)), v_on, "hidden-oncoming"))
            x_on += float(rng.uniform(6.0, 20.0))
        route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = round(2.0 * length / max(lead_speed, 0.3) + 20.0, 1)
    elif name == "doorways":
        length = 40.0
        for xd in DOOR_X_M:
            for side in (1.0, -1.0):
                door_in = side * (half + ROOM_WALL_M)
                areas.append(Area(xd - 0.5 * DOOR_WIDTH_M, min(side * half, door_in), xd + 0.5 * DOOR_WIDTH_M, max(side * half, door_in), "door"))
                far = side * (half + ROOM_WALL_M + ROOM_DEPTH_M)
                areas.append(Area(xd - 0.5 * ROOM_WIDTH_M, min(door_in, far), xd + 0.5 * ROOM_WIDTH_M, max(door_in, far), "room"))
        for xd in DOOR_X_M:
            for side in (1.0, -1.0):
                if rng.uniform() >= 0.5:
                    continue
                depart = float(rng.uniform(0.5, 12.0))
                v = float(np.clip(speed * rng.uniform(0.8, 1.3), 0.3, 2.5))
                corner_x = xd + float(rng.choice([-1.0, 1.0])) * (0.5 * ROOM_WIDTH_M - 0.5)
                deep = side * (half + ROOM_WALL_M + ROOM_DEPTH_M - 0.5)
                pts = [(corner_x, deep), (xd, side * (half + ROOM_WALL_M + 0.5)), (xd, side * (half - 0.4))]
                if rng.uniform() < 0.5:
                    pts += [(xd, -side * (half + ROOM_WALL_M + 0.5)), (xd, -side * (half + ROOM_WALL_M + 1.5))]
                else:
                    way = float(rng.choice([-1.0, 1.0]))
                    lane = -way * 0.25 * width
                    pts += [(xd + 2.0 * way, lane), (-1.0 if way < 0 else length + 1.0, lane)]
                placed.append(_walker(tuple(pts), v, "door", depart))
        route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = 60.0
    elif name == "crossing":
        length = 30.0
        wc = width
        areas.append(Area(CROSS_X_M - 0.5 * wc, half, CROSS_X_M + 0.5 * wc, half + CROSS_ARM_M, "corridor"))
        areas.append(Area(CROSS_X_M - 0.5 * wc, -half - CROSS_ARM_M, CROSS_X_M + 0.5 * wc, -half, "corridor"))
        for k in range(3):
            down = k % 2 == 0
            side = -1.0 if down else 1.0  # walking -y keeps right at lower x
            x = CROSS_X_M + side * 0.25 * wc
            y0 = (1.0 if down else -1.0) * (half + float(rng.uniform(2.0, CROSS_ARM_M - 0.5)))
            y1 = -(1.0 if down else -1.0) * (half + CROSS_ARM_M - 0.3)
            v = float(np.clip(speed * rng.uniform(1.0, 1.8), 0.5, 2.5))
            placed.append(_walker(((x, y0), (x, y1)), v, "crosser", float(rng.uniform(0.0, 4.0))))
        route = ((start[0], start[1]), (length - 1.0, y_robot))
        max_time = 60.0
    elif name == "blind-corner":
        length = 20.0
        open_ends = (True, False)
        areas.append(Area(length - width, half, length, half + LEG_M, "leg"))
        x_robot_leg = length - 0.25 * width
        route = ((start[0], start[1]), (x_robot_leg, y_robot), (x_robot_leg, half + LEG_M - 2.0))
        x_in = length - 0.75 * width
        corner_route = ((x_in, half + LEG_M - 0.5), (x_in, y_left), (-1.0, y_left))
        walkers = 3 + (round(dens * (length + LEG_M) / 10.0) if humans is None else int(humans))
        t_next = 0.0
        for g in range(walkers):
            size = int(rng.choice(GROUP_SIZES[:2])) if width >= 2.4 else 1
            v = float(np.clip(speed * rng.uniform(1.0, 2.0), 0.5, 2.5))
            placed.extend(_abreast(corner_route, size, v, "corner", t_next, g))
            t_next += float(rng.uniform(1.5, 5.0))
        dens, humans = 0.0, 0
        max_time = 60.0
    else:  # pragma: no cover - make_scenario checks the name
        raise KeyError(name)
    crowd = round(dens * length / 10.0) if humans is None else int(humans)
    return hidden_people_scene(
        name, seed, length, width, speed, dens, crowd, tuple(placed), start, route, max_time, tuple(areas),
        open_ends, SPEED_SPREAD, GROUP_SIZES,
    )

