"""Settings of the laned highway-env episode (walking lanes, walking-speed agents).

Defaults mirror peekpass's own ``laned`` scenario so the two R1 curves are
comparable: three 1 m lanes (a 3 m hallway), lane speeds 0.5, 1.0 and 1.5 m/s
(slowest lane on the right, where the robot starts behind a walker 2 m ahead),
3 agents per 10 m, a 3 m/s robot and a 50 m run. Reference: Sharma & How,
"Look Before You Leap" §V-A; Leurent, highway-env (2018).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Collision shapes an agent may have.
AGENT_SHAPES = ("disc", "box")


@dataclass(frozen=True)
class HighwayLanedConfig:
    """One laned highway-env episode.

    Attributes:
        lanes: number of lanes.
        lane_width_m: lane width [m].
        run_length_m: distance from the robot's start to its goal [m].
        lane_speeds_mps: desired speed of each lane's agents, lane 0 first [m/s].
        speed_jitter: each agent's speed is its lane's times U(1 - j, 1 + j).
        density: agents per 10 m of road (all lanes together).
        lead_gap_m: centre distance from the robot to the agent ahead of it [m].
        agent_size_m: an agent's diameter (``disc``) or the side of its square (``box``) [m].
        agent_shape: ``"disc"``: agents collide as (the polygon of) a disc of
            ``agent_size_m``, like the walkers of peekpass's own simulator;
            ``"box"``: as highway-env's axis-aligned squares, which the
            planner then sees as the disc covering the square.
        robot_radius_m: robot body radius; its box is twice this on each side [m].
        robot_v_max_mps: robot top speed [m/s].
        robot_a_max_mps2: robot acceleration limit [m/s^2].
        robot_start_lane: lane index the robot starts in.
        max_time_s: episode time limit [s].
        dt_s: planner period [s].
        substeps: highway-env physics steps per planner tick.
    """

    lanes: int = 3
    lane_width_m: float = 1.0
    run_length_m: float = 48.0
    lane_speeds_mps: tuple[float, ...] = (0.5, 1.0, 1.5)
    speed_jitter: float = 0.1
    density: float = 3.0
    lead_gap_m: float = 2.0
    agent_size_m: float = 0.5
    agent_shape: str = "disc"
    robot_radius_m: float = 0.3
    robot_v_max_mps: float = 3.0
    robot_a_max_mps2: float = 3.0
    robot_start_lane: int = 0
    max_time_s: float = 60.0
    dt_s: float = 0.1
    substeps: int = 2

    def __post_init__(self) -> None:
        if self.lanes < 1:
            raise ValueError(f"lanes must be >= 1, got {self.lanes}")
        if len(self.lane_speeds_mps) != self.lanes:
            raise ValueError(f"lane_speeds_mps needs one speed per lane ({self.lanes}), got {self.lane_speeds_mps}")
        if any(s < 0 for s in self.lane_speeds_mps):
            raise ValueError(f"lane_speeds_mps must be >= 0, got {self.lane_speeds_mps}")
        if not 0 <= self.robot_start_lane < self.lanes:
            raise ValueError(f"robot_start_lane must be in [0, {self.lanes}), got {self.robot_start_lane}")
        for name in ("lane_width_m", "run_length_m", "agent_size_m", "robot_radius_m", "robot_v_max_mps",
                     "robot_a_max_mps2", "max_time_s", "dt_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.agent_shape not in AGENT_SHAPES:
            raise ValueError(f"agent_shape must be one of {AGENT_SHAPES}, got {self.agent_shape!r}")
        if not 0 <= self.speed_jitter < 1:
            raise ValueError(f"speed_jitter must be in [0, 1), got {self.speed_jitter}")
        if self.density < 0:
            raise ValueError(f"density must be >= 0, got {self.density}")
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {self.substeps}")

    @property
    def agent_radius_m(self) -> float:
        """Radius of the disc the planner is told an agent is: the body's, or half the square's diagonal [m]."""
        if self.agent_shape == "disc":
            return 0.5 * self.agent_size_m
        return 0.5 * float(np.hypot(self.agent_size_m, self.agent_size_m))

    @property
    def width_m(self) -> float:
        """Road width, wall to wall [m]."""
        return self.lanes * self.lane_width_m

    def lane_y_m(self, lane: int) -> float:
        """Lane centre in the peekpass world frame (hallway centre line at y = 0) [m]."""
        return -0.5 * self.width_m + (lane + 0.5) * self.lane_width_m

    def replace(self, **changes: Any) -> HighwayLanedConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
