"""``SimBackend``: the built-in hallway crowd simulator behind the ``RobotBackend`` seam.

It composes the world (``sim.world``), the social-force crowd of Helbing &
Molnár (``sim.crowd``), the unicycle robot (``sim.robot``), the ray-cast
sensors (``sim.sensors``) and the episode metrics (``sim.metrics``) into the
hallway trials of Sharma & How, "Look Before You Leap". Per control tick:
``observe()`` returns what the robot's sensors see, ``send()`` stores the
twist, ``advance(dt)`` steps the robot and the crowd in physics steps of at
most ``physics_dt_s``.

Humans are tracked only while some ray hits them; a track's history covers
the time since it was (continuously) seen, up to ``HISTORY_S``, at
``HISTORY_DT_S`` spacing, newest last.

With ``perception=PerceptionConfig(mode="tracker")`` the planner's tracks come
instead from ``perception.LidarPerception``: the lidar scan's returns,
clustered, classified and tracked, through the config's fault model (missed
detections, false positives, noise, latency). ``lidar_truth()`` gives the
humans the last observation's lidar rays hit, the ground truth a tracker is
scored against. The observation's visibility grid is then the lidar's alone
(``SensorReading.lidar_visible``): space only the 12 m depth cameras cover is
space where the tracker cannot detect a person, so the planner's CVaR terms
and the fail-safe's sources count it as unseen.

A replayed recording with an annotated field (``ReplayScene.unseen_outside``,
protocol ``unseen-field/1`` of ``peekpass socnav``) limits the sensors to it:
cells outside the field are unseen and people outside it are not there for
the rays, so the planner's hidden people and the fail-safe's sources sit there.

For hardware-in-the-loop it is a ``backend.SimulatedWorld``:
``set_robot_state`` lets the CAN backend drive the robot pose from odometry
while this simulator provides humans, sensors and the episode.

With ``missions=True`` (what ``peekpass serve`` builds) a goal set with
``set_goal`` is a mission, one leg of a longer episode: reaching it (within
its tolerance) ends the leg, not the episode, so the world keeps running and
the next goal is driven at once; each leg's metrics and time limit run from
its ``set_goal``; and a contact ends the episode only when it is the robot's
doing (a wall, or a person it was driving towards), not a walker bumping
into a robot that stands still. Experiments keep the default: one goal, and
reaching it ends the episode.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from typing import Any

import numpy as np

from backend import GroundTruth, SimulatedWorld
from perception import LidarPerception, PerceptionConfig
from planner.state import Command, HumanTrack, Observation, RobotState
from sim.blind_metrics import BlindMetrics
from sim.crowd import Crowd
from sim.exposure import EXPOSURE_BOUND_MPS, ExposureMeter
from sim.metrics import CONTACT_GAP_M, EpisodeMetrics
from sim.populate import build_crowd
from sim.robot import PROFILES, SimRobot
from sim.route import Route
from sim.scenarios import FINISH_BEFORE_GOAL_M, Scenario, make_scenario, with_crowd_model
from sim.sensors import SensorParams, SensorSuite
from sim.world import Hallway

#: Spacing of track histories [s].
HISTORY_DT_S = 0.1
#: Span of track histories [s] (rows = HISTORY_S / HISTORY_DT_S + 1).
HISTORY_S = 3.2
#: Success tolerance around a goal set with ``set_goal`` [m].
GOAL_TOLERANCE_M = 0.5
#: Missions: a contact ends the episode only while the robot closes on the person faster than this [m/s].
CLOSING_CONTACT_MPS = 0.05
#: Ground-truth positions are buffered this often for track histories [s].
_RECORD_EVERY_S = 0.5 * HISTORY_DT_S
#: An episode toward the scenario's own goal ends ``"stuck"`` when the robot's best progress
#: along its route grew by less than ``STUCK_PROGRESS_M`` over the last ``STUCK_WINDOW_S``.
STUCK_WINDOW_S = 10.0
STUCK_PROGRESS_M = 0.5


class SimBackend(SimulatedWorld):
    """Simulated hallway, crowd, robot and sensors.

    Args:
        scenario: scenario name (see ``sim.scenarios.SCENARIOS``) or a ``Scenario``.
        seed: seed of the crowd and the sensor noise.
        human_speed: trial-wide human speed override [m/s].
        width_m: hallway width override [m].
        density: crowd density override [humans per 10 m].
        sensor_params: sensor geometry and noise.
        stop_on_collision: end the episode at the first contact with the robot
            moving (``EpisodeMetrics.moving_contacts``: at fault or other moving)
            or with a wall; contacts with the robot at rest never end it.
        physics_dt_s: largest physics step [s].
        missions: goals from ``set_goal`` are missions (legs of one episode, see
            the module docstring) rather than the end of the episode.
        stuck_window_s: end an episode toward the scenario's goal as ``"stuck"``
            after this long with less than ``STUCK_PROGRESS_M`` of route progress
            [s] (None: never; a goal set with ``set_goal`` never ends so).
        hidden_speed_bound_mps: walking-speed bound of hidden people in ``exposure_s``
            (``sim.exposure``) [m/s].
        perception: where the planner's tracks come from (None: truth, the visible humans).
        crowd_model: who moves the people of scenarios built from a name
            (``sim.scenarios.CROWD_MODELS``; a ``Scenario`` given keeps its own).

    Raises:
        sim.scenarios.ScenarioError: unknown scenario or bad parameter.
    """

    name = "sim"

    def __init__(
        self,
        scenario: str | Scenario = "hallway-50",
        seed: int = 0,
        human_speed: float | None = None,
        width_m: float | None = None,
        density: float | None = None,
        *,
        sensor_params: SensorParams | None = None,
        stop_on_collision: bool = True,
        physics_dt_s: float = 0.05,
        missions: bool = False,
        stuck_window_s: float | None = STUCK_WINDOW_S,
        hidden_speed_bound_mps: float = EXPOSURE_BOUND_MPS,
        perception: PerceptionConfig | None = None,
        crowd_model: str = "social-force",
    ) -> None:
        super().__init__()
        self.crowd_model = crowd_model
        self.perception = perception or PerceptionConfig()
        self.sensor_params = sensor_params or SensorParams()
        self.stop_on_collision = stop_on_collision
        self.physics_dt_s = physics_dt_s
        self.missions = missions
        self.stuck_window_s = stuck_window_s
        self.hidden_speed_bound_mps = hidden_speed_bound_mps
        self._source: str | Scenario = scenario
        self._args: dict[str, float | None] = {"human_speed": human_speed, "width_m": width_m, "density": density}
        self._build(scenario, seed, self._args)

    @classmethod
    def from_settings(cls, settings: Any, world: SimulatedWorld | None = None) -> SimBackend:
        """The settings' ``scenario`` with its ``seed``, goals as missions (``world`` is unused: this is the world).

        Raises: sim.scenarios.ScenarioError for an unknown scenario.
        """
        return cls(scenario=settings.scenario, seed=settings.seed, missions=True, crowd_model=settings.crowd_model)

    # -- construction ------------------------------------------------------
    def _build(self, scenario: str | Scenario, seed: int, args: dict[str, float | None]) -> None:
        """Build a fresh world; nothing changes when the scenario is invalid."""
        if isinstance(scenario, Scenario):
            sc = scenario
        else:
            sc = with_crowd_model(make_scenario(scenario, seed=seed, **args), self.crowd_model)  # type: ignore[arg-type]
        rng = np.random.default_rng(sc.seed)
        hallway = Hallway(sc.length_m, sc.width_m, sc.obstacles, sc.areas, sc.open_ends)
        crowd = build_crowd(sc, hallway, rng)
        self._source, self._args = scenario, dict(args)
        self.scenario = sc
        self._seed = sc.seed
        self.hallway = hallway
        self.crowd: Crowd = crowd
        self.profile = PROFILES[sc.profile]
        x, y, th = sc.robot_start
        self.robot = SimRobot(self.profile, RobotState(x, y, th))
        self.sensors = SensorSuite(self.hallway, self.sensor_params, np.random.default_rng(sc.seed + 1))
        # Protocol ``unseen-field/1`` (docs/SOCNAV.md): outside a replay's annotated field the sensors see nothing.
        self._field = None if sc.replay is None else sc.replay.unseen_outside
        self._field_cells: np.ndarray | None = None
        if self._field is not None:
            xs, ys = hallway.grid.cell_centres()
            cx, cy = np.meshgrid(xs, ys)
            self._field_cells = self._field.contains(np.stack([cx, cy], axis=-1))
        self._noise_rng = np.random.default_rng(sc.seed + 2)
        self._tracker: LidarPerception | None = None
        if self.perception.mode == "tracker":
            self._tracker = LidarPerception(self.perception, np.random.default_rng(sc.seed + 3))
        self._lidar_truth: tuple[np.ndarray, np.ndarray] = (np.zeros(0, dtype=np.int64), np.zeros((0, 2)))
        self.route = Route(sc.route)
        # With missions there is no goal until the first ``set_goal``.
        self.goal_W: np.ndarray | None = None if self.missions else np.array(sc.goal_xy, dtype=float)
        # A scenario's point goal (``Scenario.goal_tolerance_m``, the replayed plazas) is reached within
        # its tolerance, like a goal set with ``set_goal``; the hallways' far end on its finish line.
        self._goal_is_far_end = not self.missions and sc.goal_tolerance_m is None
        self._goal_tolerance_m = GOAL_TOLERANCE_M if sc.goal_tolerance_m is None else float(sc.goal_tolerance_m)
        self._goal_reached = False
        self.time_s = 0.0
        self._done = False
        self._outcome: str | None = None
        #: missions: whether a leg is running (its metrics accumulate), and when its time runs out [s]
        self._leg_open = not self.missions
        self._leg_deadline_s: float | None = None
        self._robot_collided = False
        self._new_metrics(np.array(sc.goal_xy, dtype=float))
        self._best_along_m = float(self.route.locate(self.robot.position_W).along_m)
        self._progress: deque[tuple[float, float]] = deque([(0.0, self._best_along_m)])
        self._seen_now = np.zeros(crowd.size, dtype=bool)
        self._release_noted = np.zeros(crowd.size, dtype=bool)
        self._released = 0
        self._released_hidden = 0
        self._slow = [
            (i, h.slow_at_s, h.slow_to_mps) for i, h in enumerate(sc.placed) if h.slow_at_s is not None
        ]
        n = self.crowd.size
        keep = int(np.ceil(HISTORY_S / _RECORD_EVERY_S)) + 4
        self._hist_t = np.full(keep, -np.inf)
        self._hist_xy = np.zeros((keep, n, 2))
        self._hist_ids = np.full((keep, n), -1, dtype=np.int64)
        self._hist_head = 0
        self._last_record_s = -np.inf
        self._seen_since = np.full(n, np.inf)
        self._seen_ids = np.full(n, -1, dtype=np.int64)
        self._record_history()

    def reset(
        self,
        scenario: str | Scenario | None = None,
        seed: int | None = None,
        human_speed: float | None = None,
        width_m: float | None = None,
        density: float | None = None,
    ) -> None:
        """Start a fresh episode; arguments left as None keep their current values.

        A backend built from a ``Scenario`` object restarts that same scenario
        (with a new seed if given) unless a name or an override is passed.

        Raises:
            sim.scenarios.ScenarioError: unknown scenario or bad parameter (the
                current episode is then left untouched).
        """
        args = dict(self._args)
        for key, value in (("human_speed", human_speed), ("width_m", width_m), ("density", density)):
            if value is not None:
                args[key] = value
        source = self._source if scenario is None else scenario
        if isinstance(source, Scenario) and args != self._args:
            source = source.name
        if isinstance(source, Scenario):
            if seed is not None:
                source = dataclasses.replace(source, seed=int(seed))
            self._build(source, source.seed, args)
        else:
            self._build(source, self.seed if seed is None else seed, args)

    def _new_metrics(self, goal_xy_W: np.ndarray) -> None:
        self._metrics = EpisodeMetrics(goal_xy_W, route=self.route)
        self._blind = BlindMetrics(
            self.hallway.grid, self.hallway.static_occupied, brake_mps2=self.profile.a_max_mps2,
            v_max_mps=self.profile.v_max_mps,
        )
        self._exposure = ExposureMeter(self.profile.a_max_mps2, self.hidden_speed_bound_mps)

    def set_goal(self, xy_W: np.ndarray | tuple[float, float] | None, tolerance_m: float | None = None) -> None:
        """Set (or clear, with None) the goal; success is then reaching it within ``tolerance_m``.

        Args:
            xy_W: the goal in ``W`` [m], None for none.
            tolerance_m: success radius [m]; ``GOAL_TOLERANCE_M`` when None.

        With ``missions`` each goal starts a leg: fresh metrics, the scenario's
        time limit counted from now, and reaching it ends the leg (``goal_reached``),
        not the episode. Clearing the goal ends the leg (its metrics stay as they were).
        """
        self.goal_W = None if xy_W is None else np.asarray(xy_W, dtype=float).reshape(2)
        self._goal_is_far_end = False
        self._goal_tolerance_m = GOAL_TOLERANCE_M if tolerance_m is None else float(tolerance_m)
        self._goal_reached = False
        if not self.missions:
            if self.goal_W is not None:
                self._metrics.goal_xy_W = self.goal_W
            return
        self._leg_open = self.goal_W is not None
        if self.goal_W is None:
            self._leg_deadline_s = None
            return
        self._new_metrics(self.goal_W)
        self._leg_deadline_s = self.time_s + self.scenario.max_time_s

    def set_robot_state(self, state: RobotState) -> None:
        """Overwrite the robot state (odometry from hardware in the loop)."""
        self.robot.state = state

    # -- the episode ------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Whether the episode ended (goal, collision, stuck or time limit)."""
        return self._done

    @property
    def outcome(self) -> str | None:
        """``"success"``, ``"collision"``, ``"stuck"`` or ``"timeout"`` once ``done``, else None."""
        return self._outcome

    @property
    def goal_reached(self) -> bool:
        """Whether the robot came within the tolerance of the goal set last (or crossed the finish line)."""
        return self._goal_reached

    @property
    def seed(self) -> int:
        return self._seed

    # -- ground truth for visualisation -------------------------------------
    def truth(self) -> GroundTruth:
        """Every active human, seen or not (copies)."""
        return GroundTruth(self.humans_W, self.human_radii_m, self.human_velocities_W)

    @property
    def scenario_name(self) -> str:
        return self.scenario.name

    @property
    def hallway_length_m(self) -> float:
        return self.hallway.length_m

    @property
    def hallway_width_m(self) -> float:
        return self.hallway.width_m

    @property
    def humans_W(self) -> np.ndarray:
        """``(N, 2)`` [m] positions of the humans in the hallway (a copy)."""
        return self.crowd.positions_W[self.crowd.active].copy()

    @property
    def human_velocities_W(self) -> np.ndarray:
        """``(N, 2)`` [m/s], rows as ``humans_W``."""
        return self.crowd.velocities_W[self.crowd.active].copy()

    @property
    def human_radii_m(self) -> np.ndarray:
        """``(N,)`` [m], rows as ``humans_W``."""
        return self.crowd.radii_m[self.crowd.active].copy()

    @property
    def human_ids(self) -> np.ndarray:
        """``(N,)`` ids, rows as ``humans_W``."""
        return self.crowd.ids[self.crowd.active].copy()

    @property
    def robot_state(self) -> RobotState:
        return self.robot.state

    def metrics(self) -> dict[str, Any]:
        """Live metrics of the current episode (see ``sim.metrics``) plus its identity.

        With ``missions``: of the current (or last) leg, from its ``set_goal``;
        ``outcome`` is then ``"success"`` once the leg's goal is reached.
        """
        outcome = self.outcome
        if self.missions and self._goal_reached:
            outcome = "success"
        out: dict[str, Any] = {
            "scenario": self.scenario.name,
            "seed": self.seed,
            "human_speed": self.scenario.human_speed_mps,
            "width_m": self.scenario.width_m,
            "density": self.scenario.density,
            "outcome": outcome,
        }
        out.update(self._metrics.as_dict())
        out.update(self._blind.as_dict())
        out["exposure_s"] = round(self._exposure.exposure_s, 4)
        out["released_walkers"] = self._released
        out["released_hidden"] = self._released_hidden
        return out

    # -- hooks ---------------------------------------------------------------
    def _observe(self) -> Observation:
        crowd = self.crowd
        s = self.robot.state
        present = crowd.active
        if self._field is not None:
            present = present & self._field.contains(crowd.positions_W)
        positions = np.where(present[:, None], crowd.positions_W, np.inf)
        reading = self.sensors.update(s.x_m, s.y_m, s.theta_rad, positions, crowd.radii_m,
                                      lidar_visibility=self._tracker is not None)
        if self._field_cells is not None:
            np.logical_and(reading.visible, self._field_cells, out=reading.visible)
            if reading.lidar_visible is not None:
                np.logical_and(reading.lidar_visible, self._field_cells, out=reading.lidar_visible)
        seen = reading.seen_humans & crowd.active
        self._exposure.observe(crowd.ids[seen])
        self._seen_now = seen.copy()
        # Tracks start when a human is first seen (again) and end when unseen.
        restart = seen & ((self._seen_ids != crowd.ids) | ~np.isfinite(self._seen_since))
        self._seen_since[restart] = self.time_s
        self._seen_ids[restart] = crowd.ids[restart]
        self._seen_since[~seen] = np.inf
        visible = reading.visible
        visible.flags.writeable = False
        # The planner counts as seen only where its perception can detect a person: on the
        # tracker path the lidar's coverage (the cameras reach 12 m, the lidar 8 m); the
        # blind-spot metrics keep the whole sensor suite's view.
        planner_visible = visible if reading.lidar_visible is None else reading.lidar_visible
        planner_visible.flags.writeable = False
        lidar_seen = seen if reading.lidar_seen_humans is None else reading.lidar_seen_humans & crowd.active
        self._lidar_truth = (crowd.ids[lidar_seen].copy(), crowd.positions_W[lidar_seen].copy())
        if self._tracker is not None:
            tracks = self._tracker.update(self.time_s, reading.laser_W, self.robot.position_W,
                                          self.hallway.grid, self.hallway.static_occupied)
        else:
            tracks = self._tracks(np.flatnonzero(seen))
        if self._leg_open:
            self._blind.observe(
                self.time_s, self.robot.position_W, s.theta_rad, s.v_mps, self.profile.radius_m,
                crowd.ids, crowd.positions_W, crowd.velocities_W, crowd.radii_m, seen, visible,
            )
        return Observation(
            time_s=self.time_s,
            robot=s,
            goal_W=self._planner_goal(s),
            tracks=tracks,
            grid=self.hallway.grid,
            static_occupied=self.hallway.static_occupied,
            visible=planner_visible,
            laser_W=reading.laser_W,
            robot_radius_m=self.profile.radius_m,
            v_max_mps=self.profile.v_max_mps,
            brake_mps2=self.profile.a_max_mps2,
            route_W=self.route.waypoints_W if self._goal_is_far_end and len(self.route.waypoints_W) > 2 else None,
        )

    def lidar_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """Ids ``(H,)`` and positions ``(H, 2)`` [m] of the humans the last observation's lidar rays hit."""
        return self._lidar_truth

    def _planner_goal(self, s: RobotState) -> np.ndarray | None:
        """The goal planners steer to: the route's current waypoint on a bent route, else the goal."""
        if self.goal_W is None:
            return None
        if self._goal_is_far_end and len(self.route.waypoints_W) > 2:
            return self.route.target(np.array([s.x_m, s.y_m]))
        return self.goal_W.copy()

    def _tracks(self, slots: np.ndarray) -> tuple[HumanTrack, ...]:
        if len(slots) == 0:
            return ()
        crowd = self.crowd
        k = np.arange(int(round(HISTORY_S / HISTORY_DT_S)), -1, -1)
        query = self.time_s - k * HISTORY_DT_S
        # Ring buffer oldest first; unfilled entries (time -inf) come first and are dropped.
        order = np.roll(np.arange(len(self._hist_t)), -self._hist_head)
        order = order[np.isfinite(self._hist_t[order])]
        t = self._hist_t[order]
        xy = self._hist_xy[order[:, None], slots[None, :]]
        ids = self._hist_ids[order[:, None], slots[None, :]]
        # Interpolate the ring buffer at the query times, for all tracked humans at once.
        hi = np.clip(np.searchsorted(t, query), 1, len(t) - 1) if len(t) > 1 else np.zeros(len(query), dtype=np.int64)
        lo = np.maximum(hi - 1, 0)
        span = np.where(t[hi] > t[lo], t[hi] - t[lo], 1.0)
        w = np.clip((query - t[lo]) / span, 0.0, 1.0)[:, None, None]
        hist = xy[lo] * (1 - w) + xy[hi] * w  # (K, H, 2)
        hist[-1] = crowd.positions_W[slots]
        noise = self.sensor_params.track_noise_std_m
        tracks = []
        for j, slot in enumerate(slots):
            hid = crowd.ids[slot]
            since = self._seen_since[slot]
            ok = (query >= since - 1e-9) & (query >= t[0] - 1e-9) & (ids[lo, j] == hid) & (ids[hi, j] == hid)
            ok[-1] = True
            # Keep the contiguous newest block only.
            bad = np.flatnonzero(~ok)
            first = int(bad[-1]) + 1 if len(bad) else 0
            h = hist[first:, j].copy()
            pos = crowd.positions_W[slot].copy()
            if noise > 0:
                h += self._noise_rng.normal(0.0, noise, h.shape)
                pos = h[-1].copy()
            h[-1] = pos
            h.flags.writeable = False
            pos.flags.writeable = False
            vel = crowd.velocities_W[slot].copy()
            vel.flags.writeable = False
            tracks.append(
                HumanTrack(
                    track_id=int(hid),
                    position_W=pos,
                    velocity_W=vel,
                    history_W=h,
                    history_dt_s=HISTORY_DT_S,
                    radius_m=float(crowd.radii_m[slot]),
                )
            )
        return tuple(tracks)

    def _send(self, command: Command) -> None:
        self.robot.set_command(command)

    def _advance(self, dt_s: float) -> None:
        if self.done or dt_s <= 0:
            return
        steps = max(1, int(np.ceil(dt_s / self.physics_dt_s - 1e-9)))
        h = dt_s / steps
        for _ in range(steps):
            self._physics_step(h)
            if self.done:
                break

    def _physics_step(self, dt_s: float) -> None:
        crowd = self.crowd
        for i, at, to in self._slow:
            if self.time_s + dt_s >= at and crowd.ids[i] == i:
                crowd.desired_speeds_mps[i] = to
        before = self.robot.state
        self.robot.step(dt_s)
        wall_contact = self._keep_robot_inside(before)
        robot_xy = self.robot.position_W
        robot_vel = self.robot.velocity_W
        radius = self.profile.radius_m
        # Contacts are judged after the robot moved and before the crowd reacts
        # (the crowd's hard projection would otherwise hide them), and from the gaps
        # the crowd's previous step reached before that projection (a human who
        # walked into the robot is a contact too).
        if self._leg_open:
            self._metrics.update(
                dt_s,
                robot_xy,
                self.robot.state.theta_rad,
                robot_vel,
                radius,
                crowd.ids,
                crowd.positions_W,
                crowd.velocities_W,
                crowd.radii_m,
                crowd.robot_deviation_W,
                wall_contact,
                crowd.robot_gap_before_projection_m,
            )
            self._blind.step(
                dt_s, self.time_s + dt_s, robot_xy, self.robot.state.v_mps, radius, crowd.ids, crowd.positions_W,
                crowd.radii_m,
            )
            self._exposure.step(
                dt_s, self.robot.state, radius, crowd.ids, crowd.positions_W, crowd.radii_m, crowd.active
            )
        if self.missions:
            self._robot_collided = wall_contact or self._drove_into_someone(robot_xy, robot_vel, radius)
        crowd.step(dt_s, robot_xy, robot_vel, radius)
        self._note_releases()
        self.time_s += dt_s
        self._record_history()
        if self.missions:
            self._check_leg(robot_xy)
        else:
            self._check_done(robot_xy)

    def _note_releases(self) -> None:
        """Count held walkers released in this step, and those the latest sensor update did not see."""
        new = np.isfinite(self.crowd.released_s) & ~self._release_noted
        if new.any():
            self._release_noted |= new
            self._released += int(new.sum())
            self._released_hidden += int((new & ~self._seen_now).sum())

    def _keep_robot_inside(self, before: RobotState) -> bool:
        """Stop the robot at walls and boxes; returns whether it touched one."""
        s = self.robot.state
        r = self.profile.radius_m
        xy = np.array([[s.x_m, s.y_m]])
        if bool(self.hallway.is_free(xy, r - 1e-3)[0]):
            return False
        if not self.hallway.straight:
            self.robot.state = RobotState(before.x_m, before.y_m, s.theta_rad, 0.0, s.omega_radps)
            return True
        limit = self.hallway.half_width_m - r
        y = float(np.clip(s.y_m, -limit, limit))
        x = s.x_m
        if not bool(self.hallway.is_free(np.array([[x, y]]), r - 1e-3)[0]):
            x, y = before.x_m, before.y_m
        self.robot.state = RobotState(x, y, s.theta_rad, 0.0, s.omega_radps)
        return True

    def _record_history(self) -> None:
        if self.time_s - self._last_record_s < _RECORD_EVERY_S - 1e-9:
            return
        i = self._hist_head
        self._hist_t[i] = self.time_s
        self._hist_xy[i] = self.crowd.positions_W
        self._hist_ids[i] = self.crowd.ids
        self._hist_head = (i + 1) % len(self._hist_t)
        self._last_record_s = self.time_s

    def _drove_into_someone(self, robot_xy: np.ndarray, robot_vel: np.ndarray, radius: float) -> bool:
        """A contact with an active human while the robot closes on them (``CLOSING_CONTACT_MPS``)."""
        crowd = self.crowd
        offset = crowd.positions_W - robot_xy
        centre = np.hypot(offset[:, 0], offset[:, 1])
        gap = centre - crowd.radii_m - radius
        touching = (gap < CONTACT_GAP_M) | (crowd.robot_gap_before_projection_m < CONTACT_GAP_M)
        touching &= crowd.active
        if not np.any(touching):
            return False
        closing = (offset @ robot_vel) / np.maximum(centre, 1e-9)
        return bool(np.any(touching & (closing > CLOSING_CONTACT_MPS)))

    def _check_leg(self, robot_xy: np.ndarray) -> None:
        """Missions: a collision of the robot's doing or the leg's time limit ends the episode;
        the goal ends the leg."""
        if self.stop_on_collision and self._robot_collided:
            self._done, self._outcome = True, "collision"
            return
        if self._leg_open and self.goal_W is not None and not self._goal_reached:
            if float(np.hypot(*(robot_xy - self.goal_W))) <= self._goal_tolerance_m:
                self._metrics.mark_success()
                self._goal_reached = True
                self._leg_open = False
                self._leg_deadline_s = None
                return
        if self._leg_deadline_s is not None and self.time_s >= self._leg_deadline_s - 1e-9:
            self._done, self._outcome = True, "timeout"

    def _check_done(self, robot_xy: np.ndarray) -> None:
        m = self._metrics
        if self.stop_on_collision and (m.moving_contacts or m.collisions_wall):
            self._done, self._outcome = True, "collision"
            return
        if self.goal_W is not None:
            if self._goal_is_far_end and len(self.route.waypoints_W) > 2:
                reached = self.route.locate(robot_xy).along_m >= self.route.length_m - FINISH_BEFORE_GOAL_M
            elif self._goal_is_far_end:
                reached = robot_xy[0] >= self.goal_W[0] - FINISH_BEFORE_GOAL_M
            else:
                reached = float(np.hypot(*(robot_xy - self.goal_W))) <= self._goal_tolerance_m
            if reached:
                m.mark_success()
                self._goal_reached = True
                self._done, self._outcome = True, "success"
                return
        if self._stuck(robot_xy):
            self._done, self._outcome = True, "stuck"
            return
        if self.time_s >= self.scenario.max_time_s - 1e-9:
            self._done, self._outcome = True, "timeout"

    def _stuck(self, robot_xy: np.ndarray) -> bool:
        """Whether the best route progress grew by less than ``STUCK_PROGRESS_M`` in the last window.

        Only for the scenario's own goal (route progress is measured along its
        route) and with ``stuck_window_s`` set.
        """
        window = self.stuck_window_s
        if window is None or not self._goal_is_far_end:
            return False
        self._best_along_m = max(self._best_along_m, float(self.route.locate(robot_xy).along_m))
        q = self._progress
        q.append((self.time_s, self._best_along_m))
        cut = self.time_s - window + 1e-9
        while len(q) >= 2 and q[1][0] <= cut:
            q.popleft()
        return q[0][0] <= cut and self._best_along_m - q[0][1] < STUCK_PROGRESS_M
