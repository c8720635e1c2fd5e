"""The planner's benchmark scene, shared by ``bench.planner``, ``bench.planner_scaling`` and tests.

A straight hallway with the robot at x = 10 m driving at 2 m/s, a 0.5 m/s
walker 2 m ahead in its lane and ``humans - 1`` others placed by ``rng``
either way along it; every figure of ``peekpass bench planner`` (and its
``--scaling`` sweep) is timed on these scenes.
"""

from __future__ import annotations

import numpy as np

from planner.state import Observation, RobotState
from planner.synthetic import Walker, hallway_observation

#: people in the standard scene
DEFAULT_HUMANS = 20
#: the robot's speed in the standard scene [m/s]
STANDARD_SPEED_MPS = 2.0
#: the robot's speed in the scored scenes [m/s]: at 2 m/s the fail-safe admits no candidate
#: (no contingency stops before someone hidden behind the walker could reach the robot), so the
#: critics score none; at 0.5 m/s five of the eight scenes of ``bench planner`` admit some
SCORED_SPEED_MPS = 0.5


def standard_scene(
    humans: int, rng: np.random.Generator, time_s: float, speed_mps: float = STANDARD_SPEED_MPS
) -> Observation:
    """The benchmark scene: robot at x = 10 m, 2 m/s (or ``speed_mps``), a 0.5 m/s walker 2 m ahead, others around."""
    walkers = [Walker(12.0, -0.75, 0.5, 0.0)]
    for _ in range(max(0, humans - 1)):
        direction = 1.0 if rng.random() < 0.5 else -1.0
        y = -0.75 * direction + rng.uniform(-0.35, 0.35)
        walkers.append(Walker(float(rng.uniform(4.0, 22.0)), float(y), direction * float(rng.uniform(0.5, 1.5)), 0.0))
    return hallway_observation(
        RobotState(10.0, -0.75, 0.0, speed_mps),
        tuple(walkers),
        goal_x_m=48.0,
        time_s=time_s,
        track_hidden=True,
    )
