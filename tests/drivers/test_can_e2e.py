"""End to end: the app on the CAN backend with fake ODrive nodes, driven by teleop over REST.

The wheel velocities that reach the bus must be the diff-drive kinematics of
the command the safety governor let through, and an e-stop must reach the
wheels as zero velocity.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator

import pytest

pytest.importorskip("app.main")
pytest.importorskip("sim.backend")

from fastapi.testclient import TestClient  # noqa: E402

from app.main import create_app  # noqa: E402
from app.settings import Settings  # noqa: E402
from drivers.kinematics import command_to_motors  # noqa: E402
from drivers.odrive import OdriveBackend  # noqa: E402
from planner.state import Command  # noqa: E402
from tests.drivers.conftest import wait_until  # noqa: E402


@pytest.fixture
def client() -> Iterator[TestClient]:
    settings = Settings(
        backend="can",
        fake_odrive=True,
        can_channel=f"e2e-{uuid.uuid4().hex[:8]}",
        scenario="hallway-25",
        planner="follow",
        demo=False,
        viser=False,
        wheel_radius_m=0.1,
        track_width_m=0.5,
        gear_ratio=2.0,
        left_sign=-1,
        right_sign=1,
    )
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def last_setpoints(backend: OdriveBackend) -> dict[int, float]:
    """The newest ``Set_Input_Vel`` each node received [turn/s]."""
    assert backend.fake is not None
    latest: dict[int, float] = {}
    for _t, node, vel in list(backend.fake.input_vel_log):
        latest[node] = vel
    return latest


def teleop(client: TestClient, v: float, omega: float, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        assert client.post("/api/teleop", json={"v": v, "omega": omega}).status_code == 200
        time.sleep(0.05)


def test_teleop_reaches_the_wheels_through_the_kinematics(client: TestClient) -> None:
    backend = client.app.state.runtime.backend
    assert isinstance(backend, OdriveBackend)
    wait_until(lambda: client.get("/api/state").json()["seq"] > 0, 2.0)  # first tick published
    state = client.get("/api/state").json()
    assert state["backend"] == "can"
    assert state["drive"]["state"] == "ready"
    assert state["drive"]["details"]["left"]["axis_state"] == "CLOSED_LOOP_CONTROL"

    assert client.post("/api/mode", json={"mode": "teleop"}).status_code == 200
    teleop(client, 0.3, 0.4, 0.8)  # long enough for the governor's acceleration ramp
    state = client.get("/api/state").json()
    cmd = Command(state["command"]["v"], state["command"]["omega"])
    assert cmd.v_mps > 0.1 and cmd.omega_radps > 0.1, state["safety"]
    expected = command_to_motors(cmd, backend.config.geometry)
    got = last_setpoints(backend)
    # governed command and bus frames are read a tick apart while steady: float32 frames
    assert got[0] == pytest.approx(expected.left_turns_s, rel=1e-3)
    assert got[1] == pytest.approx(expected.right_turns_s, rel=1e-3)
    assert got[0] < 0.0 < got[1]  # left motor mounted mirrored (left_sign = -1)
    # and the robot (pose from wheel odometry) moved forward and turned left
    robot = client.get("/api/state").json()["robot"]
    assert robot["v"] > 0.1 and robot["omega"] > 0.1


def test_estop_reaches_the_wheels_as_zero_velocity(client: TestClient) -> None:
    backend = client.app.state.runtime.backend
    client.post("/api/mode", json={"mode": "teleop"})
    teleop(client, 0.3, 0.0, 0.5)
    assert abs(last_setpoints(backend)[0]) > 0.1
    assert client.post("/api/estop").json()["estop"] is True
    elapsed = wait_until(lambda: all(v == 0.0 for v in last_setpoints(backend).values()), 1.0)
    assert elapsed < 0.5
    teleop(client, 0.3, 0.0, 0.3)  # latched: teleop does not move the wheels
    assert all(v == 0.0 for v in last_setpoints(backend).values())
