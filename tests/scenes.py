"""Hand-built scenes for behaviour tests: the one place tests build walkers and hallways.

Two kinds, both from the same ``Walker`` (``planner.synthetic.Walker``: position,
velocity, radius), which ``planner.synthetic.hallway_observation`` also turns
into a single occluded observation:

- ``Hallway`` and ``drive``: a kinematic hallway for planner-level closed loops
  (no simulator). Walls are an occupancy grid, walkers keep their velocity and
  ignore the robot, everything is visible, and the robot integrates its
  unicycle twist exactly as commanded, so a test sees what the planner alone
  does. ``crossing_hallway`` and ``oncoming_hallway`` are the baselines' scenes.
- ``placed_scenario``: a simulator scenario (``sim.scenarios``) with exactly
  the humans given and no random crowd.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from planner.state import GridSpec, HumanTrack, Observation, Planner, RobotState
from planner.synthetic import Walker
from sim.scenarios import HumanSpec, Scenario, make_scenario

__all__ = [
    "GOAL",
    "START",
    "DriveOutcome",
    "Hallway",
    "Walker",
    "crossing_hallway",
    "drive",
    "oncoming_hallway",
    "placed_scenario",
]

#: Goal and start of the kinematic hallway scenes: the right-hand lane, 22 m apart.
GOAL = np.array([24.0, -0.75])
START = RobotState(2.0, -0.75, 0.0)


@dataclass
class Hallway:
    """A straight hallway ``[0, length] x [-width/2, width/2]`` with walls around it."""

    length_m: float = 25.0
    width_m: float = 3.0
    resolution_m: float = 0.1
    walkers: list[Walker] = field(default_factory=list)

    def __post_init__(self) -> None:
        margin = 1.0
        self.grid = GridSpec(
            origin_x_m=-margin,
            origin_y_m=-self.width_m / 2 - margin,
            resolution_m=self.resolution_m,
            rows=int(round((self.width_m + 2 * margin) / self.resolution_m)),
            cols=int(round((self.length_m + 2 * margin) / self.resolution_m)),
        )
        xs, ys = self.grid.cell_centres()
        inside_y = np.abs(ys) < self.width_m / 2
        inside_x = (xs > -0.5) & (xs < self.length_m + 0.5)
        self.occupied = ~(inside_y[:, None] & inside_x[None, :])

    def observe(self, time_s: float, robot: RobotState, goal_W: np.ndarray, v_max: float = 3.0) -> Observation:
        tracks = tuple(_track(i, w) for i, w in enumerate(self.walkers))
        return Observation(
            time_s=time_s,
            robot=robot,
            goal_W=goal_W,
            tracks=tracks,
            grid=self.grid,
            static_occupied=self.occupied,
            visible=~self.occupied,
            v_max_mps=v_max,
        )


def _track(track_id: int, walker: Walker) -> HumanTrack:
    """``walker`` as a track with 0.8 s of constant-velocity history (newest last)."""
    pos = np.array([walker.x_m, walker.y_m])
    vel = np.array([walker.vx_mps, walker.vy_mps])
    return HumanTrack(
        track_id=track_id,
        position_W=pos,
        velocity_W=vel,
        history_W=np.stack([pos - vel * 0.1 * k for k in range(7, -1, -1)]),
        history_dt_s=0.1,
        radius_m=walker.radius_m,
    )


@dataclass
class DriveOutcome:
    reached: bool
    time_s: float
    min_human_gap_m: float
    min_wall_gap_m: float
    ticks_ms: list[float]


def drive(
    planner: Planner,
    hallway: Hallway,
    start: RobotState,
    goal_W: np.ndarray,
    max_time_s: float = 30.0,
    dt_s: float = 0.1,
    robot_radius_m: float = 0.3,
    v_max: float = 3.0,
) -> DriveOutcome:
    """Close the loop: plan, integrate the twist, move the walkers, repeat."""
    planner.reset()
    robot = start
    t = 0.0
    min_h, min_w = math.inf, math.inf
    ticks: list[float] = []
    while t < max_time_s:
        obs = hallway.observe(t, robot, goal_W, v_max)
        result = planner.plan(obs)
        ticks.append(result.compute_ms)
        cmd = result.command
        th = robot.theta_rad + cmd.omega_radps * dt_s
        x = robot.x_m + cmd.v_mps * math.cos(robot.theta_rad) * dt_s
        y = robot.y_m + cmd.v_mps * math.sin(robot.theta_rad) * dt_s
        robot = RobotState(x, y, th, cmd.v_mps, cmd.omega_radps)
        hallway.walkers = [
            dataclasses.replace(w, x_m=w.x_m + w.vx_mps * dt_s, y_m=w.y_m + w.vy_mps * dt_s)
            for w in hallway.walkers
        ]
        t += dt_s
        for w in hallway.walkers:
            gap = float(np.linalg.norm(np.array([w.x_m, w.y_m]) - robot.position_W)) - w.radius_m - robot_radius_m
            min_h = min(min_h, gap)
        min_w = min(min_w, hallway.width_m / 2 - abs(robot.y_m) - robot_radius_m)
        if float(np.linalg.norm(robot.position_W - goal_W)) < 0.3:
            return DriveOutcome(True, t, min_h, min_w, ticks)
    return DriveOutcome(False, t, min_h, min_w, ticks)


def crossing_hallway(from_left: bool) -> Hallway:
    """A walker crossing the hallway at 0.8 m/s, timed to meet a robot driving at full speed."""
    y0, vy = (1.4, -0.8) if from_left else (-1.4, 0.8)
    return Hallway(walkers=[Walker(8.0, y0, 0.0, vy)])


def oncoming_hallway() -> Hallway:
    """A walker coming down the robot's lane at 1 m/s."""
    return Hallway(walkers=[Walker(16.0, -0.75, -1.0, 0.0)])


def placed_scenario(
    humans: tuple[HumanSpec, ...],
    *,
    robot_start: tuple[float, float, float] = (2.0, -0.75, 0.0),
    length_m: float = 25.0,
    width_m: float = 3.0,
    max_time_s: float = 30.0,
) -> Scenario:
    """An ``overtake``-based scenario with exactly ``humans`` and no random crowd."""
    base = make_scenario("overtake", width_m=width_m)
    return dataclasses.replace(
        base,
        placed=humans,
        crowd_humans=0,
        robot_start=robot_start,
        length_m=length_m,
        goal_xy=(length_m - 1.0, robot_start[1]),
        max_time_s=max_time_s,
    )
