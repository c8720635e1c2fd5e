"""What holds the robot is reported as it is (issue 28 item 3, issue 29's start-up).

Each hold (e-stop latched, a fault, planner deadline misses, a hold waiting
for resume, a teleop timeout) shows in ``GET /api/state`` (``held``, and a
``source`` naming the real cause), in ``GET /api/health`` (``degraded`` with
the reason), in the stream frame, and in the log once per transition; the
demo starts no new lap while the robot cannot move. Before the control loop's
first tick ``/api/health`` says ``starting`` and teleop is a 503.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from planner.state import Observation, PlanResult
from recording.mission import MissionStatus
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime]]:
    # 5 Hz: a 0.4 s deadline fault is far from what a loaded machine's scheduling adds to a plan
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False, tick_hz=5.0), backend=HallwayBackend(),
                      planner=GoalPlanner(speed_mps=0.5))
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        assert client.post("/api/missions", json={"goal": {"x": 18.0, "y": 0.0}}).status_code == 201
        wait_for(lambda: state(client)["source"] == "planner" and state(client)["command"]["v"] > 0.1, timeout_s=10.0)
        yield client, runtime


def state(client: TestClient) -> dict[str, Any]:
    return dict(client.get("/api/state").json())


def held(client: TestClient) -> dict[str, str] | None:
    value = state(client)["held"]
    return None if value is None else dict(value)


def health(client: TestClient) -> dict[str, Any]:
    return dict(client.get("/api/health").json())


def held_records(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.name == "app.runtime.loop" and r.getMessage().startswith(("robot held", "robot released"))]


def assert_held(client: TestClient, runtime: Runtime, kind: str, reason: str) -> None:
    """Held with ``kind``/``reason`` in the state, the frame and the health, and stopped (a robot
    that was moving first brakes to rest along the governor's stored contingency)."""
    wait_for(lambda: (held(client) or {}).get("kind") == kind, timeout_s=10.0)
    wait_for(lambda: state(client)["command"] == {"v": 0.0, "omega": 0.0}, timeout_s=10.0)
    s = state(client)
    assert s["held"] == {"kind": kind, "reason": reason} and s["source"] == kind
    assert s["command"] == {"v": 0.0, "omega": 0.0}
    frame = json.loads(runtime.snapshot.frame)
    assert frame["held"]["kind"] == kind and frame["source"] == kind
    h = health(client)
    assert h["status"] == "degraded" and f"robot held ({kind}): {reason}" in h["reasons"]


def test_an_estop_then_its_reset_then_resume_name_each_cause(
    served: tuple[TestClient, Runtime], caplog: pytest.LogCaptureFixture
) -> None:
    client, runtime = served
    assert health(client)["status"] == "ok" and held(client) is None
    with caplog.at_level(logging.INFO, logger="app.runtime.loop"):
        client.post("/api/estop")
        assert_held(client, runtime, "estop", "e-stop latched: operator e-stop")
        seq = runtime.snapshot.seq
        wait_for(lambda: runtime.snapshot.seq >= seq + 5, timeout_s=10.0)
        client.post("/api/estop/reset")
        # after a reset the robot waits for a resume: source says so, not "timeout"
        assert_held(client, runtime, "hold", "on hold after e-stop: resume to drive")
        client.post("/api/mode", json={"mode": "auto"})
        wait_for(lambda: held(client) is None, timeout_s=10.0)
        assert state(client)["source"] == "planner" and health(client)["status"] == "ok"
        seq = runtime.snapshot.seq
        wait_for(lambda: runtime.snapshot.seq >= seq + 5, timeout_s=10.0)
    # once per transition, not once per tick
    assert held_records(caplog) == [
        "robot held (estop): e-stop latched: operator e-stop",
        "robot held (hold): on hold after e-stop: resume to drive",
        "robot released: it may move again",
    ]


def test_a_drive_fault_holds_the_robot_and_stays_a_hold_after_it_clears(
    served: tuple[TestClient, Runtime],
) -> None:
    client, runtime = served
    backend: HallwayBackend = runtime.backend  # type: ignore[assignment]
    backend.fault = "axis 1 heartbeat lost"
    assert_held(client, runtime, "fault", "fault: axis 1 heartbeat lost")
    assert "axis 1 heartbeat lost" in state(client)["faults"]
    client.post("/api/estop/reset")  # clears the drive's latched fault
    assert_held(client, runtime, "hold", "on hold after fault: axis 1 heartbeat lost: resume to drive")
    assert state(client)["faults"] == []


def test_planner_deadline_misses_hold_the_robot(served: tuple[TestClient, Runtime]) -> None:
    client, runtime = served
    planner: GoalPlanner = runtime.planner  # type: ignore[assignment]
    planner.delay_s = 2.5 / runtime.settings.tick_hz  # over two periods: each tick a miss
    try:
        wait_for(lambda: (held(client) or {}).get("kind") == "fault", timeout_s=10.0)
        wait_for(lambda: state(client)["command"]["v"] == 0.0, timeout_s=10.0)  # braked to rest
        s = state(client)
        assert s["held"]["reason"].startswith("fault: planner ")  # missed N deadlines / took ... ms
        assert s["source"] == "fault" and s["command"]["v"] == 0.0
        assert any(r.startswith("robot held (fault): fault: planner ") for r in health(client)["reasons"])
    finally:
        planner.delay_s = 0.0
    wait_for(lambda: (held(client) or {}).get("kind") == "hold", timeout_s=10.0)
    assert state(client)["held"]["reason"].startswith("on hold after fault: planner ")


def test_teleop_silence_is_a_timeout_hold(served: tuple[TestClient, Runtime]) -> None:
    client, runtime = served
    client.post("/api/mode", json={"mode": "teleop"})
    assert_held(client, runtime, "timeout", "no fresh teleop command")
    assert client.post("/api/teleop", json={"v": 0.5, "omega": 0.0}).status_code == 200
    wait_for(lambda: state(client)["source"] == "teleop" and held(client) is None, timeout_s=10.0)


# -- the demo while held (ticks counted, no loop thread) ---------------------------------------


def demo_runtime(tmp_path: Path) -> tuple[Runtime, HallwayBackend]:
    backend = HallwayBackend()
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=True, store=False, realtime=False),
                      backend=backend, planner=GoalPlanner())
    runtime.mission_control.start()
    runtime.tick()
    return runtime, backend


def demo_missions(runtime: Runtime) -> list[tuple[str, MissionStatus]]:
    return [(m.mission_id, m.status) for m in runtime.missions.all() if m.demo]


def test_no_new_demo_lap_starts_while_the_robot_cannot_move(tmp_path: Path) -> None:
    runtime, backend = demo_runtime(tmp_path)
    assert demo_missions(runtime) == [("m1", MissionStatus.ACTIVE)]
    runtime.estop("test")
    backend.done, backend.outcome = True, "timeout"  # the lap ends while the e-stop is latched
    for _ in range(20):
        runtime.tick()
    assert demo_missions(runtime) == [("m1", MissionStatus.FAILED)]
    assert backend.seed == 0 and backend.done  # no fresh episode either
    runtime.reset_estop()
    for _ in range(5):
        runtime.tick()
    assert demo_missions(runtime) == [("m1", MissionStatus.FAILED)]  # on hold until resumed
    runtime.set_mode("auto")
    runtime.tick()
    assert demo_missions(runtime) == [("m1", MissionStatus.FAILED), ("m2", MissionStatus.ACTIVE)]
    assert backend.seed == 1 and not backend.done


def test_turning_the_demo_on_while_held_waits_for_the_robot(tmp_path: Path) -> None:
    runtime, backend = demo_runtime(tmp_path)
    runtime.add_mission(3.0, 0.0, 0.5)  # an operator goal turns the demo off
    runtime.estop("test")
    runtime.tick()
    runtime.cancel_mission("m2")
    runtime.set_demo(True)
    for _ in range(5):
        runtime.tick()
    assert [m for m in runtime.missions.all() if not m.status.finished] == []
    runtime.reset_estop()
    runtime.set_mode("auto")
    runtime.tick()
    assert demo_missions(runtime)[-1] == ("m3", MissionStatus.ACTIVE)


# -- start-up -----------------------------------------------------------------------------------


class GatedPlanner(GoalPlanner):
    """Its first plan waits for ``gate`` (a planner compiling its kernels on a cold start)."""

    def __init__(self) -> None:
        super().__init__()
        self.gate = threading.Event()

    def plan(self, obs: Observation) -> PlanResult:
        self.gate.wait(20.0)
        return super().plan(obs)


def test_health_says_starting_and_teleop_is_a_503_until_the_first_tick(tmp_path: Path) -> None:
    planner = GatedPlanner()
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(), planner=planner)
    try:
        with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
            h = health(client)
            assert h["status"] == "starting" and h["loop_running"] and h["seq"] == 0
            assert "no tick yet" in h["reasons"][0]
            r = client.post("/api/teleop", json={"v": 0.5, "omega": 0.0})
            assert r.status_code == 503 and "starting" in r.json()["detail"]
            assert r.headers["retry-after"] == "1"
            assert runtime.governor.mode == "auto" and runtime.snapshot.seq == 0
            planner.gate.set()
            wait_for(lambda: health(client)["status"] == "ok", timeout_s=10.0)
            r = client.post("/api/teleop", json={"v": 0.5, "omega": 0.0})
            assert r.status_code == 200 and r.json()["accepted"] is True
    finally:
        planner.gate.set()
