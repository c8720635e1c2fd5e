"""The mission controller on its own: goal checks, the demo, and missions ending with the episode.

No runtime and no loop: a ``MissionController`` over the fake hallway backend
(20 m x 3 m, a pillar near x = 5.6 m) and a plain ``MissionQueue``; each test
calls what the runtime would call and counts what happened.
"""

from __future__ import annotations

import dataclasses
import uuid

import pytest

from app.runtime.errors import Conflict, InvalidRequest, NotSupported
from app.runtime.loop import Runtime
from app.runtime.mission_controller import MissionController
from app.runtime.missions import MissionQueue
from backend import RobotBackend
from planner.state import Command, Observation, RobotState
from recording.mission import MissionStatus
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend


class Counter:
    def __init__(self) -> None:
        self.planner_resets = 0
        self.records: list[bool] = []

    def reset_planner(self) -> None:
        self.planner_resets += 1

    def record(self, live: bool) -> None:
        self.records.append(live)


def controller(
    backend: RobotBackend, demo: bool = False, max_pending: int = 100
) -> tuple[MissionController, Counter]:
    counter = Counter()
    ctl = MissionController(
        backend, MissionQueue(max_pending=max_pending), demo=demo, default_seed=7,
        reset_planner=counter.reset_planner, record=counter.record,
    )
    return ctl, counter


def at(obs: Observation, x_m: float, y_m: float) -> Observation:
    return dataclasses.replace(obs, robot=RobotState(x_m, y_m, 0.0))


def test_goals_outside_the_hallway_or_in_a_wall_are_refused_with_their_field() -> None:
    backend = HallwayBackend()
    ctl, _ = controller(backend)
    obs = backend.observe()
    cases = [((25.0, 0.0), ("goal", "x")), ((10.0, 1.6), ("goal", "y")),
             ((float("nan"), 0.0), ("goal",)), ((5.65, -0.55), ("goal",))]
    for (x, y), field_path in cases:
        with pytest.raises(InvalidRequest) as err:
            ctl.add(x, y, 0.5, obs)
        assert err.value.field_path == field_path
    assert ctl.queue.all() == []
    assert backend.goal is None


def test_an_operator_goal_cancels_the_demo_and_goes_to_the_backend() -> None:
    backend = HallwayBackend()
    ctl, counter = controller(backend, demo=True)
    ctl.start()
    (demo,) = ctl.queue.all()
    assert demo.demo and demo.goal_x_m == pytest.approx(19.0)
    mission = ctl.add(10.0, 0.5, 0.5, backend.observe())
    assert ctl.demo is False
    assert [m.status for m in ctl.queue.all()] == [MissionStatus.CANCELLED, MissionStatus.ACTIVE]
    assert ctl.queue.active == mission
    assert tuple(backend.goal) == (10.0, 0.5)  # type: ignore[arg-type]
    assert counter.records == [False]


def test_a_full_queue_is_a_conflict_and_an_ended_episode_refuses_goals() -> None:
    backend = HallwayBackend()
    ctl, _ = controller(backend, max_pending=1)
    ctl.add(10.0, 0.0, 0.5, None)
    with pytest.raises(Conflict):
        ctl.add(12.0, 0.0, 0.5, None)
    backend.done, backend.outcome = True, "collision"
    with pytest.raises(NotSupported, match=r"episode has ended \(collision\)"):
        ctl.add(12.0, 0.0, 0.5, None)


def test_arrival_succeeds_the_mission_and_the_next_one_starts() -> None:
    backend = HallwayBackend()
    ctl, counter = controller(backend)
    first = ctl.add(10.0, 0.0, 0.5, None)
    second = ctl.add(15.0, 0.0, 0.5, None)
    counter.records.clear()
    ctl.update(at(backend.observe(), 9.8, 0.1))
    assert ctl.queue.get(first.mission_id).status is MissionStatus.SUCCEEDED  # type: ignore[union-attr]
    assert ctl.queue.active is not None and ctl.queue.active.mission_id == second.mission_id
    assert tuple(backend.goal) == (15.0, 0.0)  # type: ignore[arg-type]
    assert counter.records == [True, False]  # live (episode metrics) first, then the activation


def test_an_ended_episode_fails_the_mission_and_the_demo_restarts_with_the_next_seed() -> None:
    backend = HallwayBackend()
    backend.seed = 3
    ctl, counter = controller(backend, demo=True)
    ctl.start()
    ctl.activate()
    backend.done, backend.outcome = True, "timeout"
    ctl.update(backend.observe())
    old, new = ctl.queue.all()
    assert (old.status, old.reason) == (MissionStatus.FAILED, "timeout")
    assert new.demo and new.status is MissionStatus.ACTIVE
    assert backend.seed == 4 and backend.done is False
    assert counter.planner_resets == 1


class Bare(RobotBackend):
    """Hardware alone: no hallway, no episode (every base-class default)."""

    name = "bare"

    def _observe(self) -> Observation:
        raise NotImplementedError

    def _send(self, command: Command) -> None:
        pass


def test_without_a_simulated_world_there_is_no_demo_and_no_restart() -> None:
    ctl, counter = controller(Bare(), demo=True)
    ctl.start()
    assert ctl.queue.all() == [] and ctl.hallway() is None
    ctl.add(50.0, 9.0, 0.5, None)  # no hallway to check against
    assert ctl.queue.active is not None and counter.planner_resets == 0


def test_resetting_the_can_drive_without_a_simulator_is_not_supported() -> None:
    """A 409 for ``POST /api/sim/reset``, as on any backend without a simulated world."""
    from drivers.odrive import OdriveBackend, OdriveConfig
    from drivers.world import OpenFloorWorld

    drive = OdriveBackend(
        OdriveConfig(channel=f"mc-{uuid.uuid4().hex[:8]}", fake_odrive=True), world=OpenFloorWorld()
    )
    runtime = Runtime(fast_settings(demo=False, store=False), backend=drive, planner=GoalPlanner())
    try:
        with pytest.raises(NotSupported, match="backend 'can' has no simulator to reset"):
            runtime.reset_sim(seed=1)
    finally:
        drive.close()


class JudgingBackend(HallwayBackend):
    """A backend that judges goals itself (as the simulator does) and counts ``set_goal`` calls."""

    def __init__(self) -> None:
        super().__init__()
        self.reached = False
        self.goals: list[tuple[tuple[float, float] | None, float | None]] = []

    def set_goal(self, xy: tuple[float, float] | None, tolerance_m: float | None = None) -> None:
        super().set_goal(xy, tolerance_m)
        self.goals.append((xy, tolerance_m))
        self.reached = False

    @property
    def goal_reached(self) -> bool | None:
        return self.reached


def test_the_backends_verdict_decides_and_each_goal_is_set_once_with_its_tolerance() -> None:
    backend = JudgingBackend()
    ctl, _ = controller(backend)
    first = ctl.add(10.0, 0.0, 0.7, None)
    second = ctl.add(15.0, 0.0, 0.3, None)
    # the observation is at the goal, but the backend has not seen it reached: not yet
    for _ in range(5):
        ctl.update(at(backend.observe(), 10.0, 0.0))
    assert ctl.queue.active == ctl.queue.get(first.mission_id)
    backend.reached = True
    ctl.update(at(backend.observe(), 9.0, 0.0))  # reached between observations: it counts
    assert ctl.queue.get(first.mission_id).status is MissionStatus.SUCCEEDED  # type: ignore[union-attr]
    for _ in range(5):
        ctl.update(backend.observe())
    assert backend.goals == [((10.0, 0.0), 0.7), ((15.0, 0.0), 0.3)]
    assert ctl.queue.active is not None and ctl.queue.active.mission_id == second.mission_id


def test_an_ended_episode_fails_the_active_mission_and_every_queued_one() -> None:
    backend = JudgingBackend()
    ctl, _ = controller(backend)
    first, second = ctl.add(10.0, 0.0, 0.5, None), ctl.add(15.0, 0.0, 0.5, None)
    backend.done, backend.outcome = True, "collision"
    ctl.update(backend.observe())
    statuses = [(m.mission_id, m.status, m.reason) for m in ctl.queue.all()]
    assert statuses == [
        (first.mission_id, MissionStatus.FAILED, "collision"),
        (second.mission_id, MissionStatus.FAILED,
         "not started: the episode ended (collision); reset the simulation"),
    ]
    assert backend.goals[-1] == (None, None)  # nothing left to drive to


def test_cancelling_the_demo_lap_turns_the_demo_off() -> None:
    backend = HallwayBackend()
    ctl, _ = controller(backend, demo=True)
    ctl.start()
    ctl.activate()
    (lap,) = ctl.queue.all()
    ctl.cancel(lap.mission_id)
    for _ in range(3):
        ctl.update(backend.observe())
    assert ctl.demo is False and [m.status for m in ctl.queue.all()] == [MissionStatus.CANCELLED]
