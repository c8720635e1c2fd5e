"""Missions, the demo and goal validation: what the runtime does between REST goals and the episode.

Part of the dashboard app for the peek-and-pass planner of Sharma & How ("Look
Before You Leap", MIT). The ``MissionQueue`` (``app.runtime.missions``) is plain data;
this controller decides what happens to it: goals are checked against the
hallway and the map before they are queued, the active mission's goal (and
tolerance) goes to the backend (``set_goal``, once per mission), and after
each step a mission succeeds exactly when its goal was reached and fails,
with the episode's outcome as its reason, when the episode ended first.

Who judges arrival: the backend, when it has a simulated episode
(``RobotBackend.goal_reached``: the simulator checks every physics step, so
the mission's status, its stored ``success`` and its ``time_to_goal_s`` all
come from the same check); on hardware alone (``goal_reached`` is None) the
controller checks the tick's observation against the mission's tolerance.
On the simulator built for ``serve`` (``missions=True``) reaching a goal ends
the mission, not the episode, so queued goals run one after the other in the
same world; a collision or a timeout ends the episode, fails the active
mission and every queued one, and new goals are refused until a reset.

The demo keeps a mission to the far end of the hallway running; each new lap
starts a fresh episode with the next seed, and no lap starts while the robot
cannot move (held by an e-stop, a fault, a hold or a teleop timeout). The
control loop stays in ``app.runtime.loop``; it calls this controller with its lock
held.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from app.runtime.errors import Conflict, InvalidRequest, NotSupported
from app.runtime.missions import MissionQueue, QueueFull
from backend import BackendNotSupported, RobotBackend
from planner.state import Observation
from recording.mission import Mission, MissionStatus


class MissionController:
    """Mission, demo and goal-validation logic. Not thread-safe: callers hold the runtime lock.

    Args:
        backend: the robot backend whose episode the missions run in.
        queue: the mission queue it manages.
        demo: whether the demo mission runs at start.
        default_seed: the seed a demo restart counts on from when the backend has none.
        reset_planner: called after the backend started a new demo episode.
        record: told about mission changes; its argument (``live``) is True when
            called from the control loop before any episode restart, so the
            backend's metrics still describe the mission's episode.
    """

    def __init__(
        self,
        backend: RobotBackend,
        queue: MissionQueue,
        *,
        demo: bool,
        default_seed: int,
        reset_planner: Callable[[], None],
        record: Callable[[bool], None],
    ) -> None:
        self.backend = backend
        self.queue = queue
        self.demo = demo
        self._default_seed = default_seed
        self._reset_planner = reset_planner
        self._record = record
        #: the mission whose goal the backend has (None: none), once ``_goal_known``
        self._goal_of: str | None = None
        #: False until the controller first set the goal of this episode (at start, after a reset)
        self._goal_known = False
        #: a demo lap ended: the next lap starts a fresh episode
        self._lap_over = False
        #: whether the robot could move at the last tick
        self._can_move = True

    def hallway(self) -> tuple[float, float] | None:
        """``(length_m, width_m)`` of the hallway when the backend knows it."""
        length, width = self.backend.hallway_length_m, self.backend.hallway_width_m
        if length is None or width is None:
            return None
        return float(length), float(width)

    # -- operator requests --------------------------------------------------------
    def add(self, x_m: float, y_m: float, tolerance_m: float, obs: Observation | None) -> Mission:
        """Check and queue a goal; an operator goal ends the demo.

        Args:
            x_m, y_m: goal in ``W`` [m].
            tolerance_m: success radius [m].
            obs: the latest observation (its map checks the goal), or None.

        Raises:
            InvalidRequest: goal outside the hallway or inside a wall.
            NotSupported: the simulated episode has ended (reset the simulation first).
            Conflict: the mission queue is full.
        """
        self.check_goal(x_m, y_m, obs)
        if self.backend.done:
            outcome = self.backend.outcome or "ended"
            raise NotSupported(f"the episode has ended ({outcome}); reset the simulation first")
        self.queue.cancel_demo()
        try:
            mission = self.queue.add(x_m, y_m, tolerance_m)
        except QueueFull as exc:
            raise Conflict(str(exc)) from None
        self.demo = False
        self.activate()
        found = self.queue.get(mission.mission_id)
        return found if found is not None else mission

    def cancel(self, mission_id: str) -> Mission | None:
        """Cancel a queued or active mission; cancelling a running demo lap turns the demo off."""
        before = self.queue.get(mission_id)
        mission = self.queue.cancel(mission_id)
        if before is not None and before.demo and not before.status.finished:
            self.demo = False
        self.activate()
        return mission

    def set_demo(self, on: bool) -> None:
        """Turn the demo on or off; on, a lap starts now when nothing is pending, the episode
        runs and the robot can move, else at the first tick where it can (an ended episode
        is restarted first). Off, the running lap goes on to its end."""
        self.demo = on
        if on and not self.queue.pending() and self._can_move and not self.backend.done:
            self.queue_demo()
            self.activate()

    def start(self) -> None:
        """Queue the demo mission when the demo is on and nothing is pending."""
        if self.demo and not self.queue.pending():
            self.queue_demo()

    def episode_reset(self) -> None:
        """After an operator reset of the episode: unfinished missions are cancelled."""
        for mission in self.queue.all():
            if not mission.status.finished:
                self.queue.finish(mission.mission_id, MissionStatus.CANCELLED, "sim reset")
        self._goal_known = False  # the fresh episode's goal is the backend's until activate()
        self._lap_over = False
        if self.demo and self._can_move:  # else the first tick where the robot can move starts it
            self.queue_demo()
        self.activate()

    # -- goals --------------------------------------------------------------------
    def check_goal(self, x_m: float, y_m: float, obs: Observation | None) -> None:
        """Raises: InvalidRequest when the goal is not finite, outside the hallway or map, or in a wall."""
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise InvalidRequest(("goal",), "goal must be finite")
        hallway = self.hallway()
        if hallway is not None:
            length, width = hallway
            if not 0.0 <= x_m <= length:
                raise InvalidRequest(("goal", "x"), f"goal.x outside the hallway [0, {length:g}] m")
            if abs(y_m) > width / 2.0:
                raise InvalidRequest(
                    ("goal", "y"), f"goal.y outside the hallway [{-width / 2:g}, {width / 2:g}] m"
                )
        if obs is not None:
            point = np.array([x_m, y_m])
            if not bool(obs.grid.contains(point)):
                raise InvalidRequest(("goal",), "goal outside the map")
            row, col = obs.grid.world_to_cell(point)
            if bool(obs.static_occupied[int(row), int(col)]):
                raise InvalidRequest(("goal",), "goal lies inside a wall or obstacle")

    def queue_demo(self) -> None:
        """Queue a demo mission to 1 m before the far end (nothing without a known hallway)."""
        hallway = self.hallway()
        if hallway is None:
            return
        length, _ = hallway
        self.queue.add(max(0.0, length - 1.0), 0.0, 1.0, demo=True)

    def activate(self) -> None:
        """Start the next queued mission when none is active; its goal goes to the backend once."""
        mission = self.queue.activate_next()
        key = None if mission is None else mission.mission_id
        if key != self._goal_of or not self._goal_known:
            if mission is None:
                self.backend.set_goal(None)
            else:
                self.backend.set_goal((mission.goal_x_m, mission.goal_y_m), mission.tolerance_m)
            self._goal_of, self._goal_known = key, True
        self._record(False)

    # -- per tick -----------------------------------------------------------------
    def update(self, obs: Observation, can_move: bool = True) -> None:
        """After the tick's step: finish the active mission on arrival or episode end; keep the demo going.

        Args:
            obs: the tick's observation (from before the step; used only where the
                backend does not judge goals itself).
            can_move: whether the robot could move this tick (not held); no new demo
                lap starts while it cannot.
        """
        self._can_move = can_move
        done = self.backend.done
        outcome = self.backend.outcome or "episode ended"
        mission = self.queue.active
        if mission is not None:
            if self.reached(mission, obs):
                self.queue.finish(mission.mission_id, MissionStatus.SUCCEEDED)
                self._lap_over = self._lap_over or mission.demo
            elif done:
                self.queue.finish(mission.mission_id, MissionStatus.FAILED, outcome)
                self._lap_over = self._lap_over or mission.demo
        if done:
            for queued in self.queue.all():
                if queued.status is MissionStatus.QUEUED:
                    self.queue.finish(queued.mission_id, MissionStatus.FAILED,
                                      f"not started: the episode ended ({outcome}); reset the simulation")
        self._record(True)
        if self.demo and can_move and not self.queue.pending() and self.hallway() is not None:
            if self._lap_over or done:
                self._restart_demo_episode()
            else:
                self.queue_demo()
        self.activate()

    def reached(self, mission: Mission, obs: Observation) -> bool:
        """Whether ``mission`` (the active one) has reached its goal: the backend's verdict when it
        judges goals, else the observation's distance against the mission's tolerance."""
        if mission.mission_id != self._goal_of or not self._goal_known:
            return False
        verdict = self.backend.goal_reached
        if verdict is not None:
            return verdict
        dist = math.hypot(obs.robot.x_m - mission.goal_x_m, obs.robot.y_m - mission.goal_y_m)
        return dist <= mission.tolerance_m

    def _restart_demo_episode(self) -> None:
        """A new demo lap: a fresh episode (next seed, same scenario) and a mission to the far end."""
        seed = self.backend.seed
        try:
            self.backend.reset(seed=(self._default_seed if seed is None else seed) + 1)
        except BackendNotSupported:
            pass
        else:
            self._goal_known = False
            self._reset_planner()
        self._lap_over = False
        self.queue_demo()
