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


def raycast_visibility(
    grid: GridSpec, occupied: np.ndarray, eye_W: np.ndarray, range_m: float, rays: int = 4096
) -> np.ndarray:
    """``(rows, cols)`` bool: cells a ray from ``eye_W`` reaches within ``range_m`` before an
    occupied cell (the first occupied cell of each ray is seen too, as a laser sees a wall).

    For maps with walls that hide space (doors, side rooms, bends), unlike ``shadow_visibility``.
    """
    visible = np.zeros((grid.rows, grid.cols), dtype=bool)
    step = 0.5 * grid.resolution_m
    dist = np.arange(0.0, range_m + step, step)
    ang = np.linspace(0.0, 2.0 * np.pi, rays, endpoint=False)
    px = eye_W[0] + np.cos(ang)[:, None] * dist[None, :]
    py = eye_W[1] + np.sin(ang)[:, None] * dist[None, :]
    row, col = grid.world_to_cell(np.stack([px, py], axis=-1))
    inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
    r, c = np.clip(row, 0, grid.rows - 1), np.clip(col, 0, grid.cols - 1)
    hit = occupied[r, c] & inside
    # A ray ends at its first occupied cell (or where it leaves the grid).
    blocked_before = np.cumsum(hit | ~inside, axis=1) - (hit | ~inside)
    reach = inside & (blocked_before == 0)
    visible[r[reach], c[reach]] = True
    return visible


def box_map(length_m: float, y_lo_m: float, y_hi_m: float, free_boxes: tuple[tuple[float, float, float, float], ...],
            resolution_m: float = 0.05) -> tuple[GridSpec, np.ndarray]:
    """Grid over ``[0, length] x [y_lo, y_hi]`` occupied everywhere but in the ``free_boxes``
    ``(x_lo, x_hi, y_lo, y_hi)`` [m] (a cell is free when its centre is in one)."""
    rows = int(round((y_hi_m - y_lo_m) / resolution_m))
    cols = int(round(length_m / resolution_m))
    grid = GridSpec(0.0, y_lo_m, resolution_m, rows, cols)
    xs, ys = grid.cell_centres()
    free = np.zeros((rows, cols), dtype=bool)
    for x0, x1, y0, y1 in free_boxes:
        free |= ((xs[None, :] > x0) & (xs[None, :] < x1)) & ((ys[:, None] > y0) & (ys[:, None] < y1))
    return grid, ~free


def door_observation(
    robot: RobotState,
    door_x_m: float,
    door_width_m: float = 1.0,
    hallway_width_m: float = 3.0,
    room_depth_m: float = 4.0,
    room_length_m: float = 6.0,
    length_m: float = 50.0,
    range_m: float = 12.0,
    time_s: float = 0.0,
    walkers: tuple[Walker, ...] = (),
) -> Observation:
    """A hallway along +x (``|y| < width/2``) with a door in its left wall (``y = +width/2``,
    ``|x - door_x| < door_width/2``, through a 0.25 m wall) into a room ``room_length`` long
    and ``room_depth`` deep; visibility by ray casting from the robot, goal at the far end."""
    half = hallway_width_m / 2.0
    wall = 0.25
    room = (door_x_m - room_length_m / 2.0, door_x_m + room_length_m / 2.0, half + wall, half + wall + room_depth_m)
    gap = (door_x_m - door_width_m / 2.0, door_x_m + door_width_m / 2.0, half - 0.01, half + wall + 0.01)
    grid, occupied = box_map(length_m, -half - wall, half + wall + room_depth_m + wall,
                             ((-1.0, length_m + 1.0, -half, half), room, gap))
    visible = raycast_visibility(grid, occupied, robot.position_W, range_m)
    tracks = tuple(
        HumanTrack(i, np.array([w.x_m, w.y_m]), np.array([w.vx_mps, w.vy_mps]),
                   np.array([[w.x_m, w.y_m]]), 0.1, w.radius_m)
        for i, w in enumerate(walkers)
    )
    return Observation(
        time_s=time_s,
        robot=robot,
        goal_W=np.array([length_m - 1.0, 0.0]),
        tracks=tracks,
        grid=grid,
        static_occupied=occupied,
        visible=visible,
        robot_radius_m=0.3,
        v_max_mps=3.0,
    )
