"""The simulated world around a real robot: hardware-in-the-loop composition.

With the CAN drive, the robot of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways", moves for
real (its pose comes from wheel odometry) while the hallway, the humans and the
sensors come from the simulator. The CAN backend talks to that world through
the small ``World`` protocol, which ``sim.backend.SimBackend`` fulfils; when
the simulator is not installed, an empty open floor stands in so the drive
still runs (no humans, nothing occupied, everything visible).
"""

from __future__ import annotations

import logging
from typing import Any, Protocol, runtime_checkable

import numpy as np

from drivers.base import BackendError
from planner.state import Command, GridSpec, Observation, RobotState

_log = logging.getLogger(__name__)


@runtime_checkable
class World(Protocol):
    """What the CAN backend needs from the simulated world."""

    def set_robot_state(self, state: RobotState) -> None:
        """Place the robot (from odometry) before the world is sensed."""
        ...

    def observe(self) -> Observation:
        """Sense the world around the robot's current pose."""
        ...

    def advance(self, dt_s: float) -> None:
        """Move the humans on by ``dt_s`` [s]."""
        ...

    def close(self) -> None:
        """Release the world."""
        ...


class OpenFloorWorld:
    """An empty rectangle: no walls, no humans, every cell visible.

    Args:
        length_m: extent along x [m], starting at x = 0.
        width_m: extent along y [m], centred on y = 0.
        resolution_m: cell size [m].
        start: robot pose at start.
    """

    def __init__(
        self,
        length_m: float = 20.0,
        width_m: float = 4.0,
        resolution_m: float = 0.1,
        start: RobotState | None = None,
    ) -> None:
        self._grid = GridSpec(
            origin_x_m=0.0,
            origin_y_m=-0.5 * width_m,
            resolution_m=resolution_m,
            rows=int(round(width_m / resolution_m)),
            cols=int(round(length_m / resolution_m)),
        )
        self._occupied = np.zeros((self._grid.rows, self._grid.cols), dtype=bool)
        self._visible = np.ones_like(self._occupied)
        self._robot = start or RobotState(x_m=1.0, y_m=0.0, theta_rad=0.0)
        self._time_s = 0.0

    def set_robot_state(self, state: RobotState) -> None:
        self._robot = state

    def observe(self) -> Observation:
        return Observation(
            time_s=self._time_s,
            robot=self._robot,
            goal_W=None,
            tracks=(),
            grid=self._grid,
            static_occupied=self._occupied,
            visible=self._visible,
            v_max_mps=1.0,
        )

    def advance(self, dt_s: float) -> None:
        self._time_s += dt_s

    def close(self) -> None:
        pass


class WorldView:
    """Mixin for a hardware backend: shows its ``World``'s hallway, humans and metrics.

    The app reads these (when present) to draw the scene and run missions, so
    with hardware in the loop the dashboard works as on the simulator. Names
    the world lacks read as None (or an empty dict for ``metrics``).
    """

    _world: World

    def _world_attr(self, name: str) -> Any:
        return getattr(self._world, name, None)

    @property
    def scenario_name(self) -> str | None:
        return self._world_attr("scenario_name")

    @property
    def hallway_length_m(self) -> float | None:
        return self._world_attr("hallway_length_m")

    @property
    def hallway_width_m(self) -> float | None:
        return self._world_attr("hallway_width_m")

    @property
    def humans_W(self) -> np.ndarray | None:
        """``(N, 2)`` [m] simulated humans, or None."""
        return self._world_attr("humans_W")

    @property
    def human_velocities_W(self) -> np.ndarray | None:
        return self._world_attr("human_velocities_W")

    @property
    def human_radii_m(self) -> np.ndarray | None:
        return self._world_attr("human_radii_m")

    @property
    def done(self) -> bool:
        """Whether the simulated episode ended (goal, collision or time limit)."""
        return bool(self._world_attr("done"))

    @property
    def outcome(self) -> str | None:
        return self._world_attr("outcome")

    @property
    def seed(self) -> int | None:
        return self._world_attr("seed")

    def metrics(self) -> dict[str, Any]:
        """The world's episode metrics (empty without a simulator)."""
        fn = self._world_attr("metrics")
        return dict(fn()) if callable(fn) else {}

    def set_goal(self, xy_W: Any) -> None:
        """Set or clear (None) the mission goal in the world."""
        fn = self._world_attr("set_goal")
        if callable(fn):
            fn(xy_W)

    def _forward_command(self, command: Command) -> None:
        """Let the world's robot model coast on the command between odometry fixes."""
        fn = self._world_attr("send")
        if callable(fn):
            fn(command)

    def _reset_world(self, **kwargs: Any) -> None:
        """Restart the world's episode. Raises: BackendError without a simulator."""
        fn = self._world_attr("reset")
        if not callable(fn):
            raise BackendError("this backend has no simulated world to reset")
        fn(**kwargs)


def make_world(scenario: str | None, seed: int = 0) -> World:
    """The simulator's world for ``scenario`` (its robot is driven from odometry).

    Falls back to ``OpenFloorWorld`` when the simulator package is not there.
    Raises: whatever the simulator raises for an unknown scenario.
    """
    try:
        from sim.backend import SimBackend
    except ImportError:
        _log.warning("simulator not available: the CAN backend runs on an empty open floor")
        return OpenFloorWorld()
    world: World = SimBackend(seed=seed) if scenario is None else SimBackend(scenario, seed=seed)
    return world
