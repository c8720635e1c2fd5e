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

pytest.importorskip("app.web.main")
pytest.importorskip("sim.backend")

from fastapi.testclient import TestClient  # noqa: E402

from app.settings import Settings  # noqa: E402
from app.web.main import create_app  # noqa: E402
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
    for _t, node, vel in backend.fake.input_vel_log():
        latest[node] = vel
    return latest


def teleop(client: TestClient, v: float, omega: float, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        assert client.post("/api/teleop", json={"v": v, "omega": omega}).status_code == 200
        time.sleep(0.05)


def teleop_until(client: TestClient, v: float, omega: float, done, timeout_s: float = 5.0) -> None:
    """Hold the teleop command until ``done()`` (the loop may tick slowly on a loaded machine)."""
    end = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > end:
            state = client.get("/api/state").json()
            keys = ("command", "safety", "faults", "mode", "source", "rate_hz")
            pytest.fail(f"not reached within {timeout_s} s: {[(k, state[k]) for k in keys]}")
        teleop(client, v, omega, 0.1)


def governed(client: TestClient) -> Command:
    cmd = client.get("/api/state").json()["command"]
    return Command.stop() if cmd is None else Command(cmd["v"], cmd["omega"])


def test_teleop_reaches_the_wheels_through_the_kinematics(client: TestClient) -> None:
    backend = client.app.state.runtime.backend
    assert isinstance(backend, OdriveBackend)
    wait_until(lambda: client.get("/api/state").json()["seq"] > 0, 2.0)  # first tick published
    state = client.get("/api/state").json()
    assert state["backend"] == "can"
    assert state["drive"]["state"] == "ready"
    assert state["drive"]["details"]["left"]["axis_state"] == "CLOSED_LOOP_CONTROL"

    assert client.post("/api/mode", json={"mode": "teleop"}).status_code == 200
    # through the governor's acceleration ramp to a steady command
    teleop_until(client, 0.3, 0.4, lambda: governed(client).v_mps > 0.29)
    teleop(client, 0.3, 0.4, 0.3)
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
    teleop_until(client, 0.3, 0.0, lambda: abs(last_setpoints(backend).get(0, 0.0)) > 0.1)
    assert client.post("/api/estop").json()["estop"] is True
    # the next control tick zeroes the wheels (10 Hz loop; slack for a loaded machine)
    wait_until(lambda: all(v == 0.0 for v in last_setpoints(backend).values()), 1.0)
    teleop(client, 0.3, 0.0, 0.3)  # latched: teleop does not move the wheels
    assert all(v == 0.0 for v in last_setpoints(backend).values())


def test_drive_fault_shows_in_state_and_operator_reset_recovers(client: TestClient) -> None:
    backend = client.app.state.runtime.backend
    assert backend.fake is not None
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "ready", 2.0)
    backend.fake.stop_heartbeats(1)
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "fault", 2.0)
    drive = client.get("/api/state").json()["drive"]
    assert any("right node 1" in f and "no heartbeat" in f for f in drive["faults"])
    assert drive["details"]["right"]["heartbeat_age_s"] > backend.config.heartbeat_timeout_s
    # the cause is still there: the reset fails and the fault stays
    client.post("/api/estop/reset")
    assert client.get("/api/state").json()["drive"]["state"] == "fault"
    backend.fake.resume_heartbeats(1)
    client.post("/api/estop/reset")
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "ready", 2.0)
    assert backend.fake.axis(1).clear_errors_frames >= 1


def test_settings_map_onto_the_drive(client: TestClient) -> None:
    backend = client.app.state.runtime.backend
    cfg = backend.config
    assert cfg.interface == "virtual" and cfg.fake_odrive
    assert (cfg.left_node, cfg.right_node) == (0, 1)
    geom = cfg.geometry
    assert (geom.wheel_radius_m, geom.track_width_m, geom.gear_ratio) == (0.1, 0.5, 2.0)
    assert (geom.left_sign, geom.right_sign) == (-1, 1)
    assert backend.scenario_name == "hallway-25"


def moving_frames(backend: OdriveBackend, since_s: float) -> int:
    """Non-zero ``Set_Input_Vel`` frames the fake nodes received after ``since_s`` (monotonic)."""
    assert backend.fake is not None
    return sum(1 for t, _node, vel in backend.fake.input_vel_log() if t >= since_s and vel != 0.0)


def test_a_fault_reset_leaves_the_mission_on_hold_until_resume(client: TestClient) -> None:
    """ISO 3691-4, no automatic restart: heartbeat loss during a mission, heartbeats back,
    reset; the wheels get no non-zero setpoint until the operator resumes."""
    runtime = client.app.state.runtime
    backend = runtime.backend
    assert backend.fake is not None
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "ready", 2.0)
    assert client.post("/api/missions", json={"goal": {"x": 20.0, "y": 0.0}}).status_code == 201
    assert client.post("/api/mode", json={"mode": "auto"}).status_code == 200
    start = time.monotonic()
    wait_until(lambda: moving_frames(backend, start) > 0, 5.0)  # the planner drives
    backend.fake.stop_heartbeats(1)
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "fault", 2.0)
    backend.fake.resume_heartbeats(1)
    reset_at = time.monotonic()
    assert client.post("/api/estop/reset").json()["on_hold"] is True
    wait_until(lambda: client.get("/api/state").json()["drive"]["state"] == "ready", 2.0)
    seq = runtime.snapshot.seq
    wait_until(lambda: runtime.snapshot.seq >= seq + 20, 10.0)  # 20 control ticks on hold
    state = client.get("/api/state").json()
    assert state["on_hold"] and state["mission"]["status"] == "active"
    assert state["command"] == {"v": 0.0, "omega": 0.0}
    assert moving_frames(backend, reset_at) == 0, "the planner restarted without a resume"
    resumed_at = time.monotonic()
    assert client.post("/api/mode", json={"mode": "auto"}).json()["on_hold"] is False
    # Resume drives again. The simulated crowd moved on in real time during the hold, so
    # the planner may first wait for a walker in its way: the bound only guards a hang.
    try:
        wait_until(lambda: moving_frames(backend, resumed_at) > 0, 15.0)
    except BaseException:
        after = client.get("/api/state").json()
        keys = ("on_hold", "hold_reason", "maneuver", "reason", "command", "source", "safety", "faults", "warnings")
        pytest.fail(f"no wheel motion after resume: {({k: after.get(k) for k in keys})}")
