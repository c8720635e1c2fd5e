"""One planner episode inside highway-env: observe, plan, act, measure.

Every tick the env's state becomes a ``planner.state.Observation``: the road
is a straight hallway (``sim.world.Hallway``: the outer lane edges are its
walls), the agents are the discs they collide as (or, with ``agent_shape="box"``,
the discs covering their squares: half the diagonal, so a disc clearance is
never a box overlap), and peekpass's own
ray-cast sensor suite (``sim.sensors``, occluded by walls and bodies) gives
the visibility grid Y(t), the lidar points and which agents are seen; only
those become tracks, with a history kept since they were last seen. The
planner's command goes back as highway-env's continuous action
(``env.command_to_action``) and highway-env moves every body. Metrics come
from ``sim.metrics.EpisodeMetrics`` (same definitions as the built-in
simulator, and a highway-env crash is always one human collision); human path changes are not measured here (no counterfactual of the
IDM agents) and are reported as None. Reference: Sharma & How, "Look Before
You Leap" §V-A; Leurent, highway-env (2018).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.highway.config import HighwayLanedConfig
from experiments.highway.env import ROBOT_START_X_M, WalkingLanesEnv, command_to_action
from planner.state import HumanTrack, Maneuver, Observation, Planner, PlanResult, RobotState
from sim.metrics import EpisodeMetrics
from sim.sensors import SensorSuite
from sim.world import Hallway

#: Track history length kept per agent (newest last) [samples].
HISTORY_SAMPLES = 33

#: Called once per tick, after the env stepped: ``(tick, observation, plan, env)``.
TickHook = Callable[[int, Observation, PlanResult, WalkingLanesEnv], None]


@dataclass
class HighwayEpisodeResult:
    """Outcome of one highway-env episode.

    Attributes:
        metrics: flat metrics (``sim.metrics`` names plus labels and planner time).
        states: ``(T, 5)`` robot ``(x, y, theta, v, omega)`` per tick.
        maneuvers: label of each tick's plan.
    """

    metrics: dict[str, Any]
    states: np.ndarray
    maneuvers: list[str] = field(default_factory=list)


class _Observer:
    """Turns the env's bodies into observations, keeping track histories."""

    def __init__(self, settings: HighwayLanedConfig, env: WalkingLanesEnv) -> None:
        self.settings = settings
        self.env = env
        self.hallway = Hallway(ROBOT_START_X_M + settings.run_length_m + 2.0, settings.width_m)
        self.sensors = SensorSuite(self.hallway)
        self.goal_W = np.array([ROBOT_START_X_M + settings.run_length_m, settings.lane_y_m(settings.robot_start_lane)])
        self.histories: dict[int, deque[np.ndarray]] = {}
        self.prev_heading: float | None = None

    def bodies(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Agents' positions ``(H, 2)`` [m], velocities ``(H, 2)`` [m/s], radii ``(H,)`` [m]."""
        agents = self.env.agents
        pos = np.array([a.position for a in agents], dtype=float).reshape(-1, 2)
        vel = np.array([a.velocity for a in agents], dtype=float).reshape(-1, 2)
        radii = np.full(len(agents), self.settings.agent_radius_m)
        return pos, vel, radii

    def robot_state(self) -> RobotState:
        body = self.env.robot
        heading = float(body.heading)
        omega = 0.0 if self.prev_heading is None else (heading - self.prev_heading) / self.settings.dt_s
        return RobotState(float(body.position[0]), float(body.position[1]), heading, float(body.speed), omega)

    def observe(self, time_s: float) -> Observation:
        robot = self.robot_state()
        self.prev_heading = robot.theta_rad
        pos, vel, radii = self.bodies()
        reading = self.sensors.update(robot.x_m, robot.y_m, robot.theta_rad, pos, radii)
        tracks = []
        for i in range(len(pos)):
            if not reading.seen_humans[i]:
                self.histories.pop(i, None)
                continue
            history = self.histories.setdefault(i, deque(maxlen=HISTORY_SAMPLES))
            history.append(pos[i].copy())
            tracks.append(HumanTrack(
                track_id=i, position_W=pos[i].copy(), velocity_W=vel[i].copy(),
                history_W=np.array(history), history_dt_s=self.settings.dt_s, radius_m=float(radii[i]),
            ))
        return Observation(
            time_s=time_s, robot=robot, goal_W=self.goal_W.copy(), tracks=tuple(tracks),
            grid=self.hallway.grid, static_occupied=self.hallway.static_occupied, visible=reading.visible,
            laser_W=reading.laser_W, robot_radius_m=self.settings.robot_radius_m,
            v_max_mps=self.settings.robot_v_max_mps,
        )


def run_highway_episode(
    planner: Planner, settings: HighwayLanedConfig, *, seed: int = 0, on_tick: TickHook | None = None
) -> HighwayEpisodeResult:
    """Run ``planner`` on the laned highway-env road until goal, collision, leaving the road or time out.

    Args:
        planner: the planner under test.
        settings: the episode's geometry, speeds and limits.
        seed: highway-env's seed (agent placement and speeds).
        on_tick: called after every env step with what the planner saw and chose
            (``experiments.highway.trace`` records it); None for no hook.
    """
    env = WalkingLanesEnv(settings)
    env.reset(seed=seed)
    planner.reset()
    observer = _Observer(settings, env)
    metrics = EpisodeMetrics(observer.goal_W)
    half_width = 0.5 * settings.width_m
    labels = {m.value: 0.0 for m in Maneuver}
    states, maneuvers, compute_ms = [], [], []
    peeks = 0
    previous = ""
    ticks = int(round(settings.max_time_s / settings.dt_s))
    outcome = "timeout"
    for tick in range(ticks):
        obs = observer.observe(tick * settings.dt_s)
        plan = planner.plan(obs)
        label = plan.maneuver.value
        labels[label] += settings.dt_s
        peeks += int(label == Maneuver.PEEK.value and previous != label)
        previous = label
        maneuvers.append(label)
        compute_ms.append(plan.compute_ms)
        body = env.robot
        env.step(command_to_action(plan.command.v_mps, plan.command.omega_radps, float(body.speed), settings))
        if on_tick is not None:
            on_tick(tick, obs, plan, env)
        r = observer.robot_state()
        states.append([r.x_m, r.y_m, r.theta_rad, r.v_mps, r.omega_radps])
        pos, vel, radii = observer.bodies()
        wall = abs(r.y_m) + settings.robot_radius_m > half_width
        metrics.update(
            settings.dt_s, r.position_W, r.theta_rad, np.asarray(body.velocity, dtype=float),
            settings.robot_radius_m, np.arange(len(pos)), pos, vel, radii, np.zeros_like(pos), wall,
        )
        if body.crashed:
            outcome = "collision"
            break
        if abs(r.y_m) > half_width:
            outcome = "left_road"
            break
        if r.x_m >= observer.goal_W[0]:
            metrics.mark_success()
            outcome = "goal"
            break
    env.close()
    result: dict[str, Any] = dict(metrics.as_dict())
    if outcome == "collision":
        # highway-env's polygon test ended the episode: one contact however the discs measured it,
        # so every planner's crash is counted the same way (experiments.sweeps.stats.collided).
        result["collisions_human"] = max(1, int(result["collisions_human"]))
    result.update({
        "human_path_changes": None,
        "env_crashed": bool(env.robot.crashed),
        "outcome": outcome,
        "peeks": peeks,
        "planner_ms_mean": float(np.mean(compute_ms)) if compute_ms else 0.0,
        **{f"time_in_{name.lower()}_s": round(t, 4) for name, t in labels.items()},
    })
    return HighwayEpisodeResult(result, np.array(states).reshape(-1, 5), maneuvers)
