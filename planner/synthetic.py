"""Hand-built hallway observations for unit tests and the planner benchmark.

A straight hallway along +x with walls at ``y = +-width/2`` (the world frame of
planner.state), humans as discs, and a visibility map computed by shadow
casting from the robot: a cell is seen when it is within sensor range and no
human disc lies between it and the robot (the walls are straight, so they
hide nothing inside the hallway). This is the occlusion geometry of Sharma &
How, "Look Before You Leap: Socially Acceptable High-Speed Ground Robot
Navigation in Crowded Hallways": a walker in front of the robot hides a cone
of the hallway ahead of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import GridSpec, HumanTrack, Observation, RobotState


@dataclass(frozen=True)
class Walker:
    """A human in a synthetic scene: position [m], velocity [m/s], radius [m]."""

    x_m: float
    y_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    radius_m: float = 0.25


def hallway_grid(length_m: float, width_m: float, resolution_m: float = 0.05, wall_m: float = 0.25) -> tuple[GridSpec, np.ndarray]:
    """Grid and static occupancy of a hallway ``[0, length] x [-width/2, width/2]`` with walls."""
    half = width_m / 2.0
    rows = int(round((width_m + 2 * wall_m) / resolution_m))
    cols = int(round(length_m / resolution_m))
    grid = GridSpec(0.0, -half - wall_m, resolution_m, rows, cols)
    _, ys = grid.cell_centres()
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[np.abs(ys) > half, :] = True
    return grid, occupied


def shadow_visibility(
    grid: GridSpec, eye_W: np.ndarray, walkers: tuple[Walker, ...], range_m: float
) -> np.ndarray:
    """``(rows, cols)`` bool: cells within ``range_m`` of ``eye_W`` not hidden behind a walker."""
    xs, ys = grid.cell_centres()
    dx = xs[None, :] - eye_W[0]
    dy = ys[:, None] - eye_W[1]
    dist = np.hypot(dx, dy)
    visible = dist <= range_m
    ang = np.arctan2(dy, dx)
    for w in walkers:
        wx, wy = w.x_m - eye_W[0], w.y_m - eye_W[1]
        d = float(np.hypot(wx, wy))
        if d <= w.radius_m:
            continue
        half = np.arcsin(min(1.0, w.radius_m / d))
        diff = np.abs((ang - np.arctan2(wy, wx) + np.pi) % (2 * np.pi) - np.pi)
        behind = dist > d - w.radius_m
        visible &= ~(behind & (diff < half))
    return visible


def hallway_observation(
    robot: RobotState,
    walkers: tuple[Walker, ...],
    goal_x_m: float,
    length_m: float = 50.0,
    width_m: float = 3.0,
    range_m: float = 12.0,
    time_s: float = 0.0,
    v_max_mps: float = 3.0,
    robot_radius_m: float = 0.3,
    history_dt_s: float = 0.1,
    track_hidden: bool = False,
) -> Observation:
    """An observation of ``walkers`` in a hallway; walkers hidden by others are not
    tracked unless ``track_hidden`` (the benchmark tracks a fixed number of humans)."""
    grid, occupied = hallway_grid(length_m, width_m)
    eye = robot.position_W
    visible = shadow_visibility(grid, eye, walkers, range_m)
    tracks = []
    for i, w in enumerate(walkers):
        others = tuple(o for j, o in enumerate(walkers) if j != i)
        seen_here = shadow_visibility(
            GridSpec(w.x_m - 0.025, w.y_m - 0.025, 0.05, 1, 1), eye, others, range_m
        )
        if not (track_hidden or bool(seen_here[0, 0])):
            continue
        pos = np.array([w.x_m, w.y_m])
        vel = np.array([w.vx_mps, w.vy_mps])
        hist = pos[None, :] - vel[None, :] * history_dt_s * np.arange(7, -1, -1)[:, None]
        tracks.append(HumanTrack(i, pos, vel, hist, history_dt_s, w.radius_m))
    return Observation(
        time_s=time_s,
        robot=robot,
        goal_W=np.array([goal_x_m, 0.0]),
        tracks=tuple(tracks),
        grid=grid,
        static_occupied=occupied,
        visible=visible,
        robot_radius_m=robot_radius_m,
        v_max_mps=v_max_mps,
    )
