"""Scripted lidar scenes for the tracker tests: a hallway, a robot at rest, bodies moved by hand."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from perception import FaultParams, LidarPerception, PerceptionConfig
from planner.state import HumanTrack
from sim.sensors import SensorParams, SensorSuite
from sim.world import Box, Hallway

ROBOT_W = np.array([2.0, 0.0])
DT_S = 0.1


def hallway(*boxes: Box) -> Hallway:
    """A 20 m by 4 m hallway with the given boxes."""
    return Hallway(20.0, 4.0, tuple(boxes))


def run_scene(
    hall: Hallway,
    bodies: Callable[[float], np.ndarray],
    ticks: int,
    faults: FaultParams | None = None,
    seed: int = 0,
) -> list[tuple[HumanTrack, ...]]:
    """Each tick's emitted tracks, the robot at ``ROBOT_W`` facing +x and ``bodies(t)`` ``(H, 2)`` the humans."""
    sensors = SensorSuite(hall, SensorParams())
    perception = LidarPerception(PerceptionConfig(mode="tracker", faults=faults or FaultParams.none()),
                                 np.random.default_rng(seed))
    out = []
    for k in range(ticks):
        t = k * DT_S
        humans = np.asarray(bodies(t), dtype=float).reshape(-1, 2)
        reading = sensors.update(float(ROBOT_W[0]), float(ROBOT_W[1]), 0.0, humans, np.full(len(humans), 0.25))
        out.append(perception.update(t, reading.laser_W, ROBOT_W, hall.grid, hall.static_occupied))
    return out

