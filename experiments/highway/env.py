"""A highway-env environment of walking lanes with walking-speed IDM agents.

``WalkingLanesEnv`` subclasses highway-env's ``HighwayEnv`` and replaces only
the scene: straight lanes of ``lane_width_m`` laid out in peekpass's world
frame (the hallway centre line is ``y = 0``, so highway-env coordinates *are*
world coordinates), agents with half-metre bodies driven by highway-env's IDM
longitudinal model with its constants scaled to walkers and lane changes off
(laned traffic), and a robot body of the planner's size that takes
highway-env's continuous ``[acceleration, steering]`` action.

Three things of highway-env are made to fit walkers (issue 22, docs/RESULTS.md
"R1 in highway-env: the crashes traced"): the robot's and, by default, the
agents' bodies are the polygons of their discs (highway-env bodies are boxes,
and the robot's box of side ``2 r`` stuck out of the planner's disc by up to
0.12 m at its corners when it turned, an agent's by 0.10 m); an agent
never walks backwards (IDM braking took highway-env's default ``MIN_SPEED`` of
-40 m/s); and an agent follows only what overlaps its own lane
(``LanedRoad``: highway-env counts anything within 1 m of a lane's edge as in
the lane, which on 1 m lanes is the neighbouring lanes too, so fast lanes were
held up by the slow lane beside them and a robot standing in one lane stopped
the next). Reference:
Leurent, highway-env (2018); Treiber et al., "Congested traffic states in
empirical observations and microscopic simulations" (2000) for IDM; Sharma &
How, "Look Before You Leap" §V-A for the laned experiment.

This module imports highway-env at import time; import it only through
``experiments.highway.run_highway_episode``, which checks the extra is installed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.envs.highway_env import HighwayEnv
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from experiments.highway.config import HighwayLanedConfig

#: Robot start along the road [m] (as in peekpass's scenarios).
ROBOT_START_X_M = 2.0
#: Lanes run this far past the goal so agents never reach a lane end [m].
LANE_OVERRUN_M = 500.0
#: Largest steering angle the robot's action may ask for [rad].
ROBOT_MAX_STEERING_RAD = float(np.pi / 3)
#: Corners of the polygon that stands for a disc body (vertices on the circle).
DISC_POLYGON_SIDES = 16


def disc_polygon(position_W: np.ndarray, heading_rad: float, radius_m: float) -> np.ndarray:
    """``(n + 1, 2)`` corners of a disc body's polygon, closed as highway-env's ``polygon()`` is [m].

    The corners lie on the circle, so the polygon is inside the disc and
    misses it by at most ``radius (1 - cos(pi / n))`` (6 mm for a 0.3 m disc).
    """
    angles = heading_rad + np.linspace(0.0, 2.0 * np.pi, DISC_POLYGON_SIDES + 1)
    return np.asarray(np.asarray(position_W, dtype=float) + radius_m * np.column_stack([np.cos(angles), np.sin(angles)]))


class WalkingAgent(IDMVehicle):
    """An IDM agent with walker-scale constants (no lane changes)."""

    ACC_MAX = 2.0
    """Largest acceleration [m/s^2]."""
    COMFORT_ACC_MAX = 1.0
    """Desired acceleration [m/s^2]."""
    COMFORT_ACC_MIN = -3.0
    """Desired deceleration [m/s^2]."""
    DISTANCE_WANTED = 1.2
    """Desired jam distance, centre to centre [m]."""
    TIME_WANTED = 1.0
    """Desired time gap to the agent ahead [s]."""
    MAX_SPEED = 4.0
    """Speed cap [m/s]."""
    MIN_SPEED = 0.0
    """Walkers brake to a stand, never backwards [m/s]."""
    disc_radius_m: float | None = None
    """Radius of a disc-shaped agent [m]; None keeps highway-env's box."""

    def step(self, dt: float) -> None:
        """highway-env's step, then a stand instead of a negative speed.

        highway-env applies ``MIN_SPEED`` only once the speed is already below
        it, so an IDM brake could take a walker backwards for a step.
        """
        super().step(dt)
        self.speed = max(float(self.speed), self.MIN_SPEED)  # type: ignore[has-type]

    def polygon(self) -> np.ndarray:
        if self.disc_radius_m is None:
            return np.asarray(super().polygon())
        return disc_polygon(self.position, self.heading, self.disc_radius_m)

    @property
    def half_width_m(self) -> float:
        """Lateral half-extent of the body [m]."""
        return self.disc_radius_m if self.disc_radius_m is not None else 0.5 * float(self.WIDTH)


class RobotBody(Vehicle):
    """The planner-controlled body (highway-env's kinematic bicycle model).

    Its collision shape is a regular polygon inscribed in the robot's disc of
    ``radius_m`` (highway-env's separating-axis test takes any convex
    polygon), so the body highway-env collides is the one every planner plans
    with, whatever the heading.
    """

    MAX_SPEED = 3.0
    """Replaced by the settings' robot top speed [m/s]."""
    MIN_SPEED = 0.0
    """The robot does not reverse [m/s]."""
    radius_m = 0.3
    """Replaced by the settings' robot radius [m]."""

    def polygon(self) -> np.ndarray:
        return disc_polygon(self.position, self.heading, self.radius_m)

    @property
    def half_width_m(self) -> float:
        """Lateral half-extent of the body [m]."""
        return self.radius_m


class LanedRoad(Road):
    """A road whose agents follow only bodies that overlap their own lane.

    highway-env's ``Road.neighbour_vehicles`` counts a body as in a lane when
    its centre is within the lane's half-width plus 1 m, sized for 4 m car
    lanes; here a body is in a lane when its centre is within the lane's
    half-width plus the body's own half-width (the robot's: its radius), so a
    walker follows the walker ahead in its lane, and the robot once it reaches
    into that lane, and not the lanes beside it. The lanes are straight and of
    one segment, so no connected lanes are searched.
    """

    def neighbour_vehicles(self, vehicle: Vehicle, lane_index: Any = None) -> tuple[Any, Any]:
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        s = lane.local_coordinates(vehicle.position)[0]
        front: tuple[float, Any] | None = None
        rear: tuple[float, Any] | None = None
        for other in self.vehicles:
            if other is vehicle:
                continue
            s_o, lat_o = lane.local_coordinates(other.position)
            half = float(getattr(other, "half_width_m", 0.5 * float(other.WIDTH)))
            if abs(lat_o) > 0.5 * lane.width_at(s_o) + half:
                continue
            if s_o >= s and (front is None or s_o < front[0]):
                front = (s_o, other)
            if s_o < s and (rear is None or s_o > rear[0]):
                rear = (s_o, other)
        return (front[1] if front else None), (rear[1] if rear else None)


def _resize(body: Vehicle, length_m: float, width_m: float) -> None:
    """Give one body its own size (highway-env reads these per instance)."""
    body.LENGTH = length_m
    body.WIDTH = width_m
    body.diagonal = float(np.hypot(length_m, width_m))


class WalkingLanesEnv(HighwayEnv):
    """highway-env's highway with walking lanes and walking-speed agents.

    Args:
        settings: the laned episode's geometry, speeds and limits.
    """

    def __init__(self, settings: HighwayLanedConfig) -> None:
        self.settings = settings
        super().__init__(config=self.scene_config(settings))

    @staticmethod
    def scene_config(settings: HighwayLanedConfig) -> dict[str, Any]:
        """highway-env configuration: continuous action, the planner's tick, no rendering."""
        policy_hz = round(1.0 / settings.dt_s)
        return {
            "observation": {"type": "Kinematics", "vehicles_count": 5},
            "action": {
                "type": "ContinuousAction",
                "acceleration_range": (-settings.robot_a_max_mps2, settings.robot_a_max_mps2),
                "steering_range": (-ROBOT_MAX_STEERING_RAD, ROBOT_MAX_STEERING_RAD),
                "speed_range": (0.0, settings.robot_v_max_mps),
                "clip": True,
            },
            "lanes_count": settings.lanes,
            "policy_frequency": policy_hz,
            "simulation_frequency": policy_hz * settings.substeps,
            "duration": settings.max_time_s,
            "reward_speed_range": [0.0, settings.robot_v_max_mps],
            "offroad_terminal": False,
        }

    @property
    def robot(self) -> RobotBody:
        body = self.controlled_vehicles[0]
        assert isinstance(body, RobotBody)
        return body

    @property
    def agents(self) -> list[Vehicle]:
        """Every agent except the robot, in creation order."""
        return [v for v in self.road.vehicles if not isinstance(v, RobotBody)]

    def _create_road(self) -> None:
        s = self.settings
        network = RoadNetwork()
        end_x = ROBOT_START_X_M + s.run_length_m + LANE_OVERRUN_M
        for lane in range(s.lanes):
            y = s.lane_y_m(lane)
            lines = (
                LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
                LineType.CONTINUOUS_LINE if lane == s.lanes - 1 else LineType.NONE,
            )
            network.add_lane(
                "start", "end",
                StraightLane([0.0, y], [end_x, y], width=s.lane_width_m, line_types=lines,
                             speed_limit=max(s.lane_speeds_mps) * 2 + 1.0),
            )
        self.road = LanedRoad(network=network, np_random=self.np_random, record_history=False)

    def _create_vehicles(self) -> None:
        s = self.settings
        rng = self.np_random
        robot_y = s.lane_y_m(s.robot_start_lane)
        robot = RobotBody(self.road, [ROBOT_START_X_M, robot_y], heading=0.0, speed=0.0)
        robot.MAX_SPEED = s.robot_v_max_mps
        robot.radius_m = s.robot_radius_m
        _resize(robot, 2 * s.robot_radius_m, 2 * s.robot_radius_m)  # drawing and the pre-check's diagonal
        self.controlled_vehicles = [robot]
        self.road.vehicles.append(robot)

        placed = [(s.robot_start_lane, ROBOT_START_X_M + s.lead_gap_m, s.lane_speeds_mps[s.robot_start_lane])]
        road_len = ROBOT_START_X_M + s.run_length_m
        total = max(0, round(s.density * road_len / 10.0) - 1)
        for k in range(total):
            lane = k % s.lanes
            speed = s.lane_speeds_mps[lane] * float(rng.uniform(1 - s.speed_jitter, 1 + s.speed_jitter))
            for _ in range(50):
                x = float(rng.uniform(0.0, road_len))
                clear_robot = lane != s.robot_start_lane or abs(x - ROBOT_START_X_M) > 1.5
                clear_others = all(l2 != lane or abs(x - x2) > 1.5 for l2, x2, _ in placed)
                if clear_robot and clear_others:
                    placed.append((lane, x, speed))
                    break
        for lane, x, speed in placed:
            agent = WalkingAgent(
                self.road, [x, s.lane_y_m(lane)], heading=0.0, speed=speed,
                target_lane_index=("start", "end", lane), target_speed=speed, enable_lane_change=False,
            )
            _resize(agent, s.agent_size_m, s.agent_size_m)
            if s.agent_shape == "disc":
                agent.disc_radius_m = 0.5 * s.agent_size_m
            self.road.vehicles.append(agent)


def command_to_action(
    v_cmd_mps: float, omega_cmd_radps: float, speed_mps: float, settings: HighwayLanedConfig
) -> np.ndarray:
    """The unicycle command as highway-env's normalised ``[acceleration, steering]``.

    Speed: reach ``v_cmd`` within one tick, within the acceleration limit.
    Turn rate: the bicycle model turns at ``v sin(beta) / (L/2)`` with slip
    ``beta = atan(tan(delta) / 2)``; inverting gives the steering ``delta``.
    A bicycle cannot turn on the spot, so below 0.1 m/s the turn is computed
    for 0.1 m/s (a deviation from the unicycle that the planner assumes).
    """
    a_max = settings.robot_a_max_mps2
    accel = float(np.clip((v_cmd_mps - speed_mps) / settings.dt_s, -a_max, a_max))
    half_length = settings.robot_radius_m
    sin_beta = float(np.clip(omega_cmd_radps * half_length / max(speed_mps, 0.1), -0.99, 0.99))
    steering = float(np.arctan(2.0 * np.tan(np.arcsin(sin_beta))))
    steering = float(np.clip(steering, -ROBOT_MAX_STEERING_RAD, ROBOT_MAX_STEERING_RAD))
    return np.array([accel / a_max, steering / ROBOT_MAX_STEERING_RAD])
