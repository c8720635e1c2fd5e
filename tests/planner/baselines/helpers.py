"""Scenes shared by the baseline behaviour tests."""

from __future__ import annotations

import numpy as np

from planner.state import RobotState
from tests.planner.baselines.world import Hallway, Walker

GOAL = np.array([24.0, -0.75])
START = RobotState(2.0, -0.75, 0.0)


def crossing_hallway(from_left: bool) -> Hallway:
    """A walker crossing the hallway at 0.8 m/s, timed to meet a robot driving at full speed."""
    y0, vy = (1.4, -0.8) if from_left else (-1.4, 0.8)
    return Hallway(walkers=[Walker(np.array([8.0, y0]), np.array([0.0, vy]))])


def oncoming_hallway() -> Hallway:
    """A walker coming down the robot's lane at 1 m/s."""
    return Hallway(walkers=[Walker(np.array([16.0, -0.75]), np.array([-1.0, 0.0]))])
