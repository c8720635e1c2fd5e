"""No automatic restart (ISO 3691-4): after a fault or a reset the planner waits for the operator.

Each test runs a mission in ``auto`` on the simulator, injects a stop (drive
fault, planner exception, observe failure, e-stop), removes its cause, resets,
and checks the commands that reach the backend over the next ticks: braking
(the governor runs its stored contingency, never speeding up) to a stop within
``BRAKE_TICKS``, then zeros until the operator resumes (``POST /api/mode`` ->
``Runtime.set_mode``), then the planner drives again. Ticks are run by hand (``realtime=False``), so
the counts do not depend on the machine's speed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from app.runtime.loop import Runtime
from backend import BackendError, DriveStatus
from planner.state import Command, Observation
from sim.backend import SimBackend
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner

HOLD_TICKS = 30
#: a stop runs the governor's stored contingency: from 0.5 m/s at 2 m/s^2 and 20 Hz, at rest in 5 ticks
BRAKE_TICKS = 6


class RecordingSim(SimBackend):
    """The simulator, with every command it was sent kept and a drive fault to inject."""

    def __init__(self) -> None:
        super().__init__(scenario="hallway-25", seed=1)
        self.sent: list[Command] = []
        self.fault = ""
        self.observe_error = False
        self.resets = 0

    def _send(self, command: Command) -> None:
        self.sent.append(command)
        super()._send(command)

    def _observe(self) -> Observation:
        if self.observe_error:
            raise BackendError("sensor link lost")
        return super()._observe()

    def _status(self) -> DriveStatus:
        return DriveStatus(state="fault", faults=(self.fault,)) if self.fault else DriveStatus()

    def _reset_faults(self) -> None:
        self.resets += 1


def moving(commands: list[Command]) -> int:
    return sum(1 for c in commands if c.v_mps != 0.0 or c.omega_radps != 0.0)


def braking_to_rest(commands: list[Command], speeds: list[float]) -> bool:
    """Each command slower than the robot moved when it was sent (``speeds``, observed at those
    ticks), and at rest after ``BRAKE_TICKS``."""
    braking = all(abs(c.v_mps) < v or c == Command.stop() for c, v in zip(commands, speeds, strict=True))
    return braking and moving(commands[BRAKE_TICKS:]) == 0


@pytest.fixture
def driving(tmp_path: Path) -> tuple[Runtime, RecordingSim, GoalPlanner]:
    """A runtime driving a mission in auto on the simulator (no loop thread)."""
    backend, planner = RecordingSim(), GoalPlanner(speed_mps=0.5)
    runtime = Runtime(fast_settings(data_dir=tmp_path, realtime=False, demo=False, store=False),
                      backend=backend, planner=planner)
    runtime.add_mission(20.0, 0.0, 0.5)
    for _ in range(5):
        runtime.tick()
    assert moving(backend.sent[-3:]) == 3, "the mission drives before the fault"
    return runtime, backend, planner


def ticks(runtime: Runtime, n: int) -> list[float]:
    """Run ``n`` ticks; the robot's observed speed at each (0 without an observation)."""
    speeds = []
    for _ in range(n):
        obs = runtime.tick().obs
        speeds.append(0.0 if obs is None else abs(obs.robot.v_mps))
    return speeds


def assert_held_then_resumed(runtime: Runtime, backend: RecordingSim) -> None:
    """After the reset: HOLD_TICKS ticks braking to rest and staying there, then resume drives."""
    mark = len(backend.sent)
    speeds = ticks(runtime, HOLD_TICKS)
    assert len(backend.sent) - mark == HOLD_TICKS
    assert braking_to_rest(backend.sent[mark:], speeds), "the planner restarted without a resume"
    assert runtime.governor.on_hold and runtime.snapshot.decision is not None
    assert "resume" in runtime.snapshot.decision.reasons[0]
    assert runtime.missions.active is not None, "the mission is still there, waiting"
    runtime.set_mode("auto")  # the operator's explicit Auto / resume
    mark = len(backend.sent)
    ticks(runtime, 3)
    assert moving(backend.sent[mark:]) == 3
    assert not runtime.governor.on_hold


def test_a_drive_fault_reset_leaves_the_planner_on_hold(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    backend.fault = "right node 1: no heartbeat"
    mark = len(backend.sent)
    speeds = ticks(runtime, 3)
    assert braking_to_rest(backend.sent[mark:], speeds)
    assert runtime.governor.hold_reason.startswith("fault: right node 1")
    backend.fault = ""  # the cause is gone (heartbeats back) ...
    runtime.reset_estop()  # ... and the operator resets
    assert backend.resets == 1
    assert_held_then_resumed(runtime, backend)


def test_a_fault_that_clears_by_itself_does_not_restart_the_robot(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    backend.fault = "bus error"
    ticks(runtime, 2)
    backend.fault = ""  # gone without any reset
    assert_held_then_resumed(runtime, backend)


def test_a_planner_exception_that_stops_does_not_restart_the_robot(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, planner = driving
    planner.fail = True
    ticks(runtime, 2)
    assert any("planner error" in f for f in runtime.snapshot.faults)
    planner.fail = False
    runtime.tick()
    assert not runtime.snapshot.faults
    assert_held_then_resumed(runtime, backend)


def test_an_observe_failure_does_not_restart_the_robot(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    backend.observe_error = True
    ticks(runtime, 2)
    assert backend.sent[-1] == Command.stop()
    backend.observe_error = False
    assert_held_then_resumed(runtime, backend)


def test_an_estop_reset_leaves_the_planner_on_hold(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    runtime.estop()
    ticks(runtime, 2)
    assert runtime.reset_estop() is True
    assert_held_then_resumed(runtime, backend)


def test_resuming_while_the_fault_is_still_there_does_not_drive(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    backend.fault = "axis error"
    ticks(runtime, 2)
    runtime.set_mode("auto")  # pressed too early: the fault is still active
    mark = len(backend.sent)
    speeds = ticks(runtime, 5)
    assert braking_to_rest(backend.sent[mark:], speeds)
    backend.fault = ""
    assert_held_then_resumed(runtime, backend)


def test_teleop_still_drives_while_the_planner_is_on_hold(
    driving: tuple[Runtime, RecordingSim, GoalPlanner],
) -> None:
    runtime, backend, _ = driving
    backend.fault = "axis error"
    ticks(runtime, 2)
    backend.fault = ""
    runtime.reset_estop()
    runtime.teleop(0.3, 0.0)  # a deliberate operator command
    mark = len(backend.sent)
    runtime.tick()
    assert moving(backend.sent[mark:]) == 1 and runtime.governor.on_hold
