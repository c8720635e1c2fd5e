"""An independent crowd model: JuPedSim's pedestrians in the project's hallways (``--crowd-model jupedsim``).

JuPedSim (Forschungszentrum Jülich, ``jupedsim`` on the package index) is a
maintained pedestrian-dynamics simulator. This crowd hands the motion of the
scenario's people to its **collision-free speed model** (``CollisionFreeSpeedModelV2``;
Tordeux, Chraibi & Seyfried, "Collision-free speed model for pedestrian
dynamics", 2016): a first-order model in which each pedestrian walks at
``min(v0, max(0, (s - l) / T))`` (``s`` the distance to the nearest neighbour
ahead in the walking direction, ``l`` the sum of radii, ``T`` the time gap)
in a direction turned away from neighbours and walls by exponential
repulsions. JuPedSim's default parameters are used unchanged (time gap 1 s,
neighbour repulsion 8 over 0.1 m, wall repulsion 5 over 0.02 m); only the
body radius (0.25 m) and each person's desired speed come from the scenario.
Nothing is shared with ``sim.forces`` or ``sim.steering``.

What is built from the scenario:

- **geometry**: the union of the free rectangles (``Hallway.free_rects``: the
  main hallway, extended ``OPEN_END_M`` beyond each open end, and every
  ``Area``) minus the static boxes, as one shapely polygon;
- **journeys**: a routed person (``HumanSpec.route``) walks waypoint stages
  at their route's points (reached within ``sim.crowd.WAYPOINT_REACHED_M``)
  and leaves at an exit stage round its last point; a hallway walker walks to
  a waypoint just past their exit end in their own lane and leaves there, and
  re-enters at their entry end (new id) once there is room, as the built-in
  crowd does; routed people depart at their ``depart_s``;
- **the robot** is one more JuPedSim agent, on a direct-steering journey,
  radius the robot's, that JuPedSim pedestrians treat like any neighbour
  (they slow down behind it and turn away from it). It is moved kinematically
  along the robot's true motion: every step its target is set to where the
  robot is at the step's end and its desired speed to the distance over the
  step, with its own repulsions switched off, so it covers exactly the robot's
  path (to 1e-12 m) unless a pedestrian is within its time gap (0.1 s, the
  least JuPedSim allows) of it, i.e. in contact; it then lags and catches up
  at the next steps (``robot_lag_m`` records the largest lag). The robot is
  therefore a moving obstacle the pedestrians avoid by position, not by
  anticipating its velocity (the model does not read neighbours' velocities).

Not modelled here (the built-in crowd's rules): the sight rule (JuPedSim's
pedestrians react to the robot from the start, seen or not), overtaking
lanes, the rear-walker variants, the human-path-change counterfactual
(``robot_deviation_W`` stays zero, so ``human_path_changes`` is 0), and held
or oblivious walkers (the ``emerge-*`` scenes are refused).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from sim.crowd import WAYPOINT_REACHED_M, Crowd
from sim.scene import Scenario, ScenarioError
from sim.world import Hallway

#: How far the walkable area reaches beyond an open hallway end [m].
OPEN_END_M = 2.0
#: JuPedSim's iteration step [s] (its recommended default).
JPS_DT_S = 0.01
#: The robot agent's time gap [s]: the least JuPedSim accepts.
ROBOT_TIME_GAP_S = 0.1
#: Free gap needed round a person entering or departing [m] (as ``CrowdParams.spawn_clearance_m``).
SPAWN_GAP_M = 0.4
#: x where absent people are parked [m] (as ``sim.crowd``).
PARKED_X_M = -1.0e4


def available() -> bool:
    """Whether the ``jupedsim`` package can be imported."""
    try:
        import jupedsim  # noqa: F401
    except ImportError:
        return False
    return True


def check_scenario(scenario: Scenario) -> None:
    """Refuse scenarios this crowd cannot run, naming why.

    Raises:
        ScenarioError: JuPedSim is not installed, the scenario has held or
            oblivious walkers, or it replays a recording.
    """
    if not available():
        raise ScenarioError("--crowd-model jupedsim needs the jupedsim package (pip install 'peekpass[jupedsim]')")
    if scenario.replay is not None:
        raise ScenarioError("a replayed recording has no crowd model (its people are replayed as recorded)")
    if any(h.oblivious or h.hold_until_within_m is not None for h in scenario.placed):
        raise ScenarioError(
            f"--crowd-model jupedsim does not model held or oblivious walkers (scenario {scenario.name!r}); "
            "it runs the hallway and hidden-people scenes"
        )


def walkable_polygon(hallway: Hallway) -> Any:
    """The free space of ``hallway`` as a shapely polygon: free rectangles (open ends extended) minus boxes."""
    import shapely

    rects = []
    for x0, y0, x1, y1 in hallway.free_rects:
        x0 = max(float(x0), -OPEN_END_M)
        x1 = min(float(x1), hallway.length_m + OPEN_END_M)
        rects.append(shapely.box(x0, float(y0), x1, float(y1)))
    free = shapely.union_all(rects)
    for x0, y0, x1, y1 in hallway.boxes:
        free = free.difference(shapely.box(float(x0), float(y0), float(x1), float(y1)))
    return free


class JuPedSimCrowd(Crowd):
    """The scenario's people moved by JuPedSim's collision-free speed model (see the module docstring).

    A ``sim.crowd.Crowd`` to the backend (same constructor, same arrays; slots,
    ids, parking and re-entry as there); ``step`` iterates JuPedSim instead of
    the social force. Held and oblivious walkers are not modelled
    (``check_scenario`` refuses them).
    """

    #: The social force's compiled kernels are never run: JuPedSim moves the people.
    fixed_kernels = "numpy"

    def _start_model(self) -> None:
        """Start the JuPedSim simulation and place every present person in it."""
        self.kernels = "jupedsim"
        n = self.size
        self.robot_lag_m = 0.0
        self._polygon = walkable_polygon(self.hallway)
        self._agent = np.full(n, -1, dtype=np.int64)  # JuPedSim agent id of each slot (-1: none)
        self._stage = np.full(n, -1, dtype=np.int64)  # current stage index within the slot's journey
        self._robot_agent = -1
        self._journeys: list[tuple[int, list[int]]] = []  # per slot: (journey id, stage ids)
        self._departed = ~(self.routed & (self.depart_s > 0))
        self._start_sim()
        waiting = self.routed & (self.depart_s > 0)
        for i in range(n):
            if waiting[i]:
                self._unplace(i)
            else:
                self._add(i, self.positions_W[i], 0)

    # -- building ----------------------------------------------------------------
    def _start_sim(self) -> None:
        """A fresh JuPedSim simulation with this crowd's geometry and journeys (none of its agents)."""
        import jupedsim as jps

        self._jps = jps
        self._sim = jps.Simulation(model=jps.CollisionFreeSpeedModelV2(), geometry=self._polygon, dt=JPS_DT_S)
        self._journeys = [self._journey(i) for i in range(self.size)]
        steer = self._sim.add_direct_steering_stage()
        self._robot_journey = (self._sim.add_journey(jps.JourneyDescription([steer])), steer)

    def _journey(self, i: int) -> tuple[int, list[int]]:
        """Slot ``i``'s journey: waypoints then an exit (routed), or its lane's far end then an exit."""
        import shapely

        jps = self._jps
        sim = self._sim
        h = self.hallway
        route = self.routes[i]
        if route is not None:
            points = [(float(x), float(y)) for x, y in route[1:]]
            last = points[-1] if points else (float(route[0][0]), float(route[0][1]))
            exit_area = shapely.box(last[0] - WAYPOINT_REACHED_M, last[1] - WAYPOINT_REACHED_M,
                                    last[0] + WAYPOINT_REACHED_M, last[1] + WAYPOINT_REACHED_M)
            stages = [sim.add_waypoint_stage(p, WAYPOINT_REACHED_M) for p in points[:-1]]
        else:
            ahead = self.directions[i] > 0
            x_end = h.length_m + 0.5 if ahead else -0.5
            stages = [sim.add_waypoint_stage((x_end, float(self.lane_y_m[i])), WAYPOINT_REACHED_M)]
            x0, x1 = (h.length_m, h.length_m + OPEN_END_M) if ahead else (-OPEN_END_M, 0.0)
            exit_area = shapely.box(x0, -h.half_width_m, x1, h.half_width_m)
        exit_area = exit_area.intersection(self._polygon)
        stages.append(sim.add_exit_stage(exit_area))
        journey = jps.JourneyDescription(stages)
        for a, b in zip(stages[:-1], stages[1:], strict=True):
            journey.set_transition_for_stage(a, jps.Transition.create_fixed_transition(b))
        return sim.add_journey(journey), stages

    def _add(self, i: int, xy: np.ndarray, stage: int) -> bool:
        """Put slot ``i`` into JuPedSim at ``xy`` heading for its ``stage``-th stage; False if it does not fit."""
        journey, stages = self._journeys[i]
        params = self._jps.CollisionFreeSpeedModelV2AgentParameters(
            position=(float(xy[0]), float(xy[1])), journey_id=journey, stage_id=stages[stage],
            desired_speed=float(self.desired_speeds_mps[i]), radius=float(self.radii_m[i]),
        )
        try:
            agent = self._sim.add_agent(params)
        except RuntimeError:  # too close to another agent or outside the walkable area
            return False
        self._agent[i] = agent
        self._stage[i] = stage
        self.active[i] = True
        self.positions_W[i] = xy
        self.velocities_W[i] = 0.0
        return True

    def _unplace(self, i: int) -> None:
        self.active[i] = False
        self.positions_W[i] = (PARKED_X_M, 0.0)
        self.velocities_W[i] = 0.0
        self._agent[i] = -1

    # -- stepping ------------------------------------------------------------------
    def step(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray | None = None,
        robot_velocity_W: np.ndarray | None = None,
        robot_radius_m: float = 0.3,
    ) -> None:
        """Advance ``dt_s`` [s]: the robot agent along the robot's motion, everyone else by JuPedSim."""
        iterations = max(1, int(round(dt_s / JPS_DT_S)))
        self._move_robot(robot_xy_W, robot_radius_m, iterations * JPS_DT_S)
        self._sync_speeds()
        before = self.positions_W.copy()
        self._sim.iterate(iterations)
        self.time_s += dt_s
        live = {a.id: a for a in self._sim.agents()}
        for i in np.flatnonzero(self._agent >= 0):
            a = live.get(int(self._agent[i]))
            if a is None:  # reached its exit stage
                self._unplace(int(i))
                continue
            xy = np.array(a.position, dtype=float)
            self.velocities_W[i] = (xy - before[i]) / dt_s
            self.positions_W[i] = xy
            self._stage[i] = self._journeys[i][1].index(a.stage_id)
        if robot_xy_W is not None and self._robot_agent >= 0:
            here = np.array(self._sim.agent(self._robot_agent).position)
            self.robot_lag_m = max(self.robot_lag_m, float(np.hypot(*(here - np.asarray(robot_xy_W)))))
        self._enter(robot_xy_W, robot_radius_m)

    def _move_robot(self, robot_xy_W: np.ndarray | None, radius_m: float, span_s: float) -> None:
        """Steer the robot agent to the robot's position at the end of this step (add it on the first)."""
        if robot_xy_W is None:
            return
        xy = (float(robot_xy_W[0]), float(robot_xy_W[1]))
        if self._robot_agent < 0:
            journey, stage = self._robot_journey
            params = self._jps.CollisionFreeSpeedModelV2AgentParameters(
                position=xy, journey_id=journey, stage_id=stage, desired_speed=0.0, radius=float(radius_m),
                time_gap=ROBOT_TIME_GAP_S, strength_neighbor_repulsion=0.0, strength_geometry_repulsion=0.0,
            )
            try:
                self._robot_agent = self._sim.add_agent(params)
            except RuntimeError:  # someone stands where the robot is: try again next step
                pass
            return
        agent = self._sim.agent(self._robot_agent)
        here = np.array(agent.position, dtype=float)
        dist = float(np.hypot(xy[0] - here[0], xy[1] - here[1]))
        if dist > 1e-12 and self._inside(xy):
            agent.target = xy
            agent.model.desired_speed = dist / span_s
        else:
            agent.model.desired_speed = 0.0

    def _inside(self, xy: tuple[float, float]) -> bool:
        """Whether a point is in the walkable area (JuPedSim refuses targets outside it)."""
        import shapely

        return bool(shapely.contains_xy(self._polygon, xy[0], xy[1]))

    def _sync_speeds(self) -> None:
        """Desired speeds changed by the scenario (a walker slowing down) reach JuPedSim."""
        for i in np.flatnonzero(self._agent >= 0):
            model = self._sim.agent(int(self._agent[i])).model
            want = float(self.desired_speeds_mps[i])
            if model.desired_speed != want:
                model.desired_speed = want

    def _room(self, xy: np.ndarray, r: float, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> bool:
        others = self.active
        d = np.hypot(self.positions_W[others, 0] - xy[0], self.positions_W[others, 1] - xy[1])
        if np.any(d < self.radii_m[others] + r + SPAWN_GAP_M):
            return False
        if robot_xy_W is not None and np.hypot(robot_xy_W[0] - xy[0], robot_xy_W[1] - xy[1]) < robot_radius_m + r + SPAWN_GAP_M:
            return False
        return bool(self.hallway.is_free(xy.reshape(1, 2), r)[0])

    def _enter(self, robot_xy_W: np.ndarray | None, robot_radius_m: float) -> None:
        """Departures of routed people that are due, and re-entry of hallway walkers who left."""
        for i in np.flatnonzero(~self.active):
            route = self.routes[i]
            if route is not None:
                if self.depart_s[i] > 0 and self.time_s >= self.depart_s[i] - 1e-9 and not self._departed[i]:
                    if self._room(route[0], float(self.radii_m[i]), robot_xy_W, robot_radius_m) and self._add(
                        int(i), np.asarray(route[0], dtype=float), 0
                    ):
                        self._departed[i] = True
                continue
            if not self.respawn:
                continue
            r = float(self.radii_m[i])
            x = r if self.directions[i] > 0 else self.hallway.length_m - r
            xy = np.array([x, float(self.lane_y_m[i])])
            if self._room(xy, r, robot_xy_W, robot_radius_m) and self._add(int(i), xy, 0):
                self.ids[i] = self._next_id
                self._next_id += 1

    # -- copies (the panic counterfactual forks the world) ---------------------------
    def __deepcopy__(self, memo: dict[int, Any]) -> JuPedSimCrowd:
        """A copy with its own JuPedSim simulation: every agent re-added where it is, on the stage it heads for.

        The collision-free speed model keeps no state but positions and stages, so
        the copy goes on as the original would.
        """
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            if key not in ("_sim", "_jps", "_journeys", "_robot_journey", "_polygon"):
                setattr(new, key, copy.deepcopy(value, memo))
        new._polygon = self._polygon
        new._start_sim()
        for i in np.flatnonzero(self._agent >= 0):
            new._agent[i] = -1
            if not new._add(int(i), self.positions_W[i], int(self._stage[i])):
                new._unplace(int(i))
        new._robot_agent = -1
        return new
