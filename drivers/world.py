"""What the CAN drive overlays on its real robot: a ``SimulatedWorld`` (hardware in the loop).

With the CAN drive, the robot of Sharma & How, "Look Before You Leap: Socially
Acceptable High-Speed Ground Robot Navigation in Crowded Hallways", moves for
real (its pose comes from wheel odometry) while the hallway, the humans and the
sensors come from a ``backend.SimulatedWorld`` that the app builds (the
simulator, ``sim.backend.SimBackend``). ``WorldView`` gives the hardware
backend the world's episode and ground truth; ``OpenFloorWorld`` stands in
when there is no simulator, so the drive still runs (no humans, nothing
occupied, everything visible, no episode).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from backend import GroundTruth, SimulatedWorld
from planner.state import Command, GridSpec, Observation, RobotState


class OpenFloorWorld(SimulatedWorld):
    """An empty rectangle: no walls, no humans, every cell visible, no episode.

    It keeps every episode default of ``RobotBackend``: never done, no metrics,
    no ground truth, and ``reset`` raises ``BackendNotSupported``.

    Args:
        length_m: extent along x [m], starting at x = 0.
        width_m: extent along y [m], centred on y = 0.
        resolution_m: cell size [m].
        start: robot pose at start.
    """

    name = "open-floor"

    def __init__(
        self,
        length_m: float = 20.0,
        width_m: float = 4.0,
        resolution_m: float = 0.1,
        start: RobotState | None = None,
    ) -> None:
        super().__init__()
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

    def _observe(self) -> Observation:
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

    def _send(self, command: Command) -> None:
        pass

    def _advance(self, dt_s: float) -> None:
        self._time_s += dt_s


class WorldView:
    """Mixin for a hardware backend: its ``SimulatedWorld``'s episode and ground truth.

    Overrides the ``RobotBackend`` episode members by forwarding each to
    ``self._world``, so with hardware in the loop the dashboard and missions
    work as on the simulator; on an ``OpenFloorWorld`` they keep the defaults.
    """

    _world: SimulatedWorld

    @property
    def scenario_name(self) -> str | None:
        return self._world.scenario_name

    @property
    def hallway_length_m(self) -> float | None:
        return self._world.hallway_length_m

    @property
    def hallway_width_m(self) -> float | None:
        return self._world.hallway_width_m

    @property
    def done(self) -> bool:
        """Whether the simulated episode ended (goal, collision or time limit)."""
        return self._world.done

    @property
    def outcome(self) -> str | None:
        return self._world.outcome

    @property
    def seed(self) -> int | None:
        return self._world.seed

    def metrics(self) -> dict[str, Any]:
        """The world's episode metrics (empty without a simulator)."""
        return dict(self._world.metrics())

    def set_goal(self, xy_W: tuple[float, float] | None, tolerance_m: float | None = None) -> None:
        """Set or clear (None) the mission goal in the world."""
        self._world.set_goal(xy_W, tolerance_m)

    @property
    def goal_reached(self) -> bool | None:
        """Whether the world saw the robot reach its goal (None: the world does not judge goals)."""
        return self._world.goal_reached

    def truth(self) -> GroundTruth | None:
        """The world's humans, seen or not (None without a simulator)."""
        return self._world.truth()

    def _forward_command(self, command: Command) -> None:
        """Let the world's robot model coast on the command between odometry fixes."""
        self._world.send(command)
