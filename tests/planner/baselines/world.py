"""A tiny hand-built hallway for planner-level tests (no simulator needed).

Walls are an occupancy grid; humans walk at constant velocity and ignore the
robot, so a test sees what the planner alone does; the robot integrates its
unicycle twist exactly as commanded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.state import GridSpec, HumanTrack, Observation, Planner, RobotState


@dataclass
class Walker:
    """A constant-velocity human [m, m/s]."""

    position_W: np.ndarray
    velocity_W: np.ndarray
    radius_m: float = 0.25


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
        tracks = tuple(
            HumanTrack(
                track_id=i,
                position_W=w.position_W.copy(),
                velocity_W=w.velocity_W.copy(),
                history_W=np.stack([w.position_W - w.velocity_W * 0.1 * k for k in range(7, -1, -1)]),
                history_dt_s=0.1,
                radius_m=w.radius_m,
            )
            for i, w in enumerate(self.walkers)
        )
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
        for w in hallway.walkers:
            w.position_W = w.position_W + w.velocity_W * dt_s
        t += dt_s
        for w in hallway.walkers:
            gap = float(np.linalg.norm(w.position_W - robot.position_W)) - w.radius_m - robot_radius_m
            min_h = min(min_h, gap)
        min_w = min(min_w, hallway.width_m / 2 - abs(robot.y_m) - robot_radius_m)
        if float(np.linalg.norm(robot.position_W - goal_W)) < 0.3:
            return DriveOutcome(True, t, min_h, min_w, ticks)
    return DriveOutcome(False, t, min_h, min_w, ticks)
