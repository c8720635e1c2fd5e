"""``SimulatedWorld``: the simulated surroundings a hardware backend overlays (hardware in the loop).

With the CAN drive, the robot moves for real (its pose comes from wheel
odometry) while the hallway, the humans, the sensors and the episode come
from a simulated world. The hardware backend hands the world its pose before
every observation (``set_robot_state``) and forwards the episode members
(``done``, ``reset``, ``set_goal``, ``metrics``, ``truth`` ...) to it. A
world is a ``RobotBackend`` whose robot can be placed from outside:
``sim.backend.SimBackend`` is one, ``drivers.world.OpenFloorWorld`` (an empty
floor, for when no simulator is installed) another. ``app`` builds the world
and passes it in, so ``drivers`` never imports ``sim``.
"""

from __future__ import annotations

from abc import abstractmethod

from backend.base import RobotBackend
from planner.state import RobotState


class SimulatedWorld(RobotBackend):
    """A backend whose robot pose is set from outside (odometry of real hardware)."""

    @abstractmethod
    def set_robot_state(self, state: RobotState) -> None:
        """Place the robot before the world is sensed (the next ``observe()``)."""
