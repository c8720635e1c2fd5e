"""The ``ros`` backend against a rosbridge v2 server written in the tests (``fake_rosbridge``).

Each hold case (stale scan, stale odometry, delayed messages, malformed or
wrongly typed messages, a dropped connection, a clock jump backwards and
ahead) is injected at the server or the simulated robot: the backend latches
a fault, publishes zero velocity exactly once, then nothing, refuses motion,
and only an explicit ``reset_faults()`` resumes it, and only once the cause is
gone. Commands arrive on ``/cmd_vel`` one per ``send`` (one per control tick
in the app's loop), in order. Without a tracks topic the people come from the
lidar tracker on the scans (a walker in the simulated robot's hallway), or
nobody with ``people="none"``. Waits are bounded liveness checks, never rates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest

from backend import BackendInitError, DriveState, MotorFault, backend_class
from drivers.ros.backend import RosBackend, RosHold
from drivers.ros.config import RosConfig
from planner.state import Command
from tests.drivers.conftest import wait_until
from tests.drivers.fake_rosbridge import FakeRobot, FakeRosbridge, Walker, stamp

#: generous: the hold tests wait for it, the healthy ones must not trip it on a loaded machine
HEALTHY_STALE_S = 2.0


@pytest.fixture
def bridge() -> Iterator[FakeRosbridge]:
    with FakeRosbridge() as server:
        yield server


@pytest.fixture
def robot(bridge: FakeRosbridge) -> Iterator[FakeRobot]:
    with FakeRobot(bridge) as bot:
        yield bot


@pytest.fixture
def prompt_reconnects() -> Iterator[None]:
    """roslibpy retries a lost connection every 0.1 s while the test runs.

    Its own schedule starts 1 s after the loss and grows 2.7-fold per failed try
    (1 s, then 3.7 s, 11 s after it, ...): a try or two that fail under a loaded
    suite made the reconnect outlast the test's 10 s waits. What the test checks
    is the backend around the reconnect, not roslibpy's backoff.
    """
    from roslibpy.comm.comm_asyncio import AsyncioRosBridgeClientFactory as Factory

    initial, most = Factory.initialDelay, Factory.maxDelay
    Factory.set_initial_delay(0.1)
    Factory.set_max_delay(0.1)
    yield
    Factory.set_initial_delay(initial)
    Factory.set_max_delay(most)


def make(bridge: FakeRosbridge, **overrides: object) -> RosBackend:
    config = RosConfig(**{"rosbridge": bridge.url, "connect_timeout_s": 5.0, **overrides})  # type: ignore[arg-type]
    backend = RosBackend(config)
    backend.start()
    return backend


@pytest.fixture
def ros(bridge: FakeRosbridge, robot: FakeRobot) -> Iterator[RosBackend]:
    backend = make(bridge, stale_after_s=HEALTHY_STALE_S)
    yield backend
    backend.close()


def cmd_vels(bridge: FakeRosbridge) -> list[tuple[float, float]]:
    out = []
    for _, msg in list(bridge.received.get("/cmd_vel", [])):
        twist = msg.get("twist", msg)
        out.append((twist["linear"]["x"], twist["angular"]["z"]))
    return out


def assert_held_after(bridge: FakeRosbridge, backend: RosBackend, before: int, cause: str) -> None:
    """Held for ``cause``: one zero after ``before`` commands, then silence and refused motion."""
    wait_until(lambda: backend.status().faulted, timeout_s=5.0)
    status = backend.status()
    assert status.state is DriveState.FAULT
    assert any(cause in f for f in status.faults), status.faults
    wait_until(lambda: bridge.count("/cmd_vel") >= before + 1, timeout_s=5.0)
    for _ in range(5):
        backend.send(Command.stop())  # the loop's stops while held: not published
    with pytest.raises(RosHold, match=cause):
        backend.send(Command(0.5, 0.0))
    time.sleep(0.3)
    assert cmd_vels(bridge)[before:] == [(0.0, 0.0)]


def test_registered_as_ros_and_built_from_settings() -> None:
    from app.settings import Settings

    cls = backend_class("ros")
    assert cls is RosBackend and cls.uses_world is False
    settings = Settings(backend="ros", ros_rosbridge="ws://robot.lab:9091", ros_distro="jazzy",
                        ros_scan_topic="/front/scan", ros_stale_after_s=0.3, viser=False)
    backend = cls.from_settings(settings)
    assert isinstance(backend, RosBackend)
    cfg = backend.config
    assert (cfg.host, cfg.port, cfg.distro, cfg.scan_topic, cfg.stale_after_s) == (
        "robot.lab", 9091, "jazzy", "/front/scan", 0.3)
    assert cfg.stamped is True  # Jazzy: TwistStamped unless the setting says otherwise
    assert RosConfig().stamped is False and (RosConfig().odom_frame, RosConfig().base_frame,
                                             RosConfig().laser_frame) == ("odom", "base_link", "laser")


def test_start_subscribes_and_advertises_with_ros2_types(bridge: FakeRosbridge, ros: RosBackend) -> None:
    ops = [op for op in bridge.ops if op[0] in ("subscribe", "advertise")]
    assert ops == [("subscribe", "/scan"), ("subscribe", "/odom"), ("advertise", "/cmd_vel")]
    assert bridge.topics["/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert ros.status().state is DriveState.READY and not ros.status().faulted


def test_observation_comes_from_the_scans_and_odometry(robot: FakeRobot, ros: RosBackend) -> None:
    wait_until(lambda: ros.status().details["received"]["scan"] >= 5, timeout_s=5.0)
    obs = ros.observe()
    grid = obs.grid
    assert obs.static_occupied.shape == obs.visible.shape == (grid.rows, grid.cols)
    assert (obs.robot.x_m, obs.robot.y_m) == pytest.approx((0.0, 0.0), abs=1e-9)
    # walls at y = +-1.5 m: returns there, accumulated into the map; the corridor between is seen and free
    assert len(obs.laser_W) > 100 and abs(abs(obs.laser_W[:, 1]) - 1.5).max() < 1e-6
    row, col = grid.world_to_cell(obs.laser_W)
    assert obs.static_occupied[row, col].mean() > 0.9
    r0, c0 = grid.world_to_cell(obs.robot.position_W)
    assert obs.visible[r0, c0] and not obs.static_occupied[r0, c0]
    assert obs.tracks == ()  # no tracks topic: the lidar tracker, and nobody walks this hallway


def test_each_send_publishes_one_twist_in_order(bridge: FakeRosbridge, ros: RosBackend) -> None:
    sent = [(0.1 * k, 0.05 * k) for k in range(1, 9)]
    for v, w in sent:
        ros.send(Command(v, w))
    wait_until(lambda: bridge.count("/cmd_vel") >= len(sent), timeout_s=5.0)
    assert cmd_vels(bridge) == sent  # JSON floats round-trip exactly
    assert ros.status().details["cmd_vel_published"] == len(sent)


def test_non_finite_command_is_published_as_zero(bridge: FakeRosbridge, ros: RosBackend) -> None:
    ros.send(Command(math.nan, 0.3))
    wait_until(lambda: bridge.count("/cmd_vel") >= 1, timeout_s=5.0)
    assert cmd_vels(bridge) == [(0.0, 0.0)]


def test_twist_stamped_on_jazzy(bridge: FakeRosbridge, robot: FakeRobot) -> None:
    backend = make(bridge, distro="jazzy")
    try:
        backend.send(Command(0.4, -0.2))
        wait_until(lambda: bridge.count("/cmd_vel") >= 1, timeout_s=5.0)
        msg = bridge.received["/cmd_vel"][0][1]
        assert bridge.topics["/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
        assert msg["header"]["frame_id"] == "base_link" and msg["header"]["stamp"]["sec"] > 1_000_000_000
        assert (msg["twist"]["linear"]["x"], msg["twist"]["angular"]["z"]) == (0.4, -0.2)
    finally:
        backend.close()


@pytest.mark.parametrize("topic", ["/scan", "/odom"])
def test_stale_topic_holds_until_an_explicit_resume(bridge: FakeRosbridge, robot: FakeRobot, topic: str) -> None:
    backend = make(bridge)
    try:
        backend.send(Command(0.3, 0.0))
        robot.paused.add(topic)
        assert_held_after(bridge, backend, 1, f"stale {topic}")
        with pytest.raises(RosHold, match=f"cannot resume: stale {topic}"):
            backend.reset_faults()
        robot.paused.discard(topic)
        wait_until(lambda: backend.status().details[f"{topic[1:]}_age_s"] < 0.2, timeout_s=5.0)
        assert backend.status().faulted  # fresh data alone resumes nothing
        backend.reset_faults()
        assert not backend.status().faulted
        backend.send(Command(0.2, 0.0))
        wait_until(lambda: bridge.count("/cmd_vel") >= 3, timeout_s=5.0)
        assert cmd_vels(bridge)[-1] == (0.2, 0.0)
    finally:
        backend.close()


def test_the_default_stale_limit_is_half_a_second() -> None:
    from drivers.ros.health import StreamClock

    assert RosConfig().stale_after_s == 0.5 and RosConfig().clock_jump_s == 1.0
    clock = StreamClock("/scan", 0.5, 1.0)
    clock.record(100.0, 10.0)
    assert clock.stale(10.5) == "" and "stale /scan" in clock.stale(10.51)


def test_delayed_messages_hold(bridge: FakeRosbridge, robot: FakeRobot) -> None:
    backend = make(bridge)
    try:
        bridge.delay_s = 1.5  # everything to the client arrives 1.5 s late: a 1.5 s gap first
        assert_held_after(bridge, backend, 0, "stale /")
    finally:
        bridge.delay_s = 0.0
        backend.close()


@pytest.mark.parametrize("fault", ["malformed", "wrong_type"])
def test_malformed_or_wrongly_typed_scans_are_dropped_and_the_scan_goes_stale(
        bridge: FakeRosbridge, robot: FakeRobot, fault: str) -> None:
    backend = make(bridge)
    try:
        getattr(robot, fault).add("/scan")
        assert_held_after(bridge, backend, 0, "stale /scan")
        details = backend.status().details
        assert details["dropped"]["scan"] > 0 and details["last_error"].startswith("scan:")
        getattr(robot, fault).discard("/scan")
        wait_until(lambda: backend.status().details["scan_age_s"] < 0.2, timeout_s=5.0)
        backend.reset_faults()
        assert not backend.status().faulted
    finally:
        backend.close()


def test_dropped_connection_holds_and_resumes_after_the_reconnect(
    bridge: FakeRosbridge, robot: FakeRobot, prompt_reconnects: None
) -> None:
    backend = make(bridge, stale_after_s=HEALTHY_STALE_S)
    try:
        backend.send(Command(0.3, 0.0))
        wait_until(lambda: bridge.count("/cmd_vel") >= 1, timeout_s=5.0)
        # the bridge can count the publish before the backend's "ready" listener has counted the
        # connect (seen once, fc20): wait for the count, then check there was exactly one
        wait_until(lambda: backend.status().details["connects"] >= 1, timeout_s=5.0)
        assert (bridge.connections, backend.status().details["connects"]) == (1, 1)
        bridge.drop()  # the server goes on accepting: the next try connects
        wait_until(lambda: backend.status().faulted, timeout_s=5.0)
        assert any("connection" in f and "lost" in f for f in backend.status().faults)
        with pytest.raises(RosHold):
            backend.send(Command(0.3, 0.0))
        backend.send(Command.stop())
        # roslibpy reconnects by itself; the subscriptions and the advertisement come back (bounded
        # generously: liveness on a loaded machine, not a rate)
        wait_until(lambda: backend.status().details["connected"] and backend.status().details["connects"] >= 2,
                   timeout_s=30.0)
        wait_until(lambda: bridge.connections >= 2, timeout_s=30.0)  # the server runs its handler after the handshake
        wait_until(lambda: bridge.subscribers("/scan") == 1 and bridge.subscribers("/odom") == 1, timeout_s=30.0)
        wait_until(lambda: (backend.status().details["scan_age_s"] or 9.0) < 0.3, timeout_s=30.0)
        assert backend.status().faulted  # reconnected, still held
        backend.reset_faults()
        backend.send(Command(0.1, 0.0))
        wait_until(lambda: cmd_vels(bridge)[-1:] == [(0.1, 0.0)], timeout_s=30.0)
        assert (0.3, 0.0) in cmd_vels(bridge) and cmd_vels(bridge).count((0.1, 0.0)) == 1
    finally:
        backend.close()


@pytest.mark.parametrize(("offset_s", "cause"), [(-5.0, "stamp went back"), (3.0, "ahead")])
def test_clock_jump_holds(bridge: FakeRosbridge, robot: FakeRobot, offset_s: float, cause: str) -> None:
    backend = make(bridge, stale_after_s=HEALTHY_STALE_S)
    try:
        robot.stamp_offset_s["/odom"] = offset_s
        assert_held_after(bridge, backend, 0, cause)
        assert any(f.startswith("clock jump on /odom") for f in backend.status().faults)
        # the clock is re-based on the jumped stamps: fresh odometry makes the resume possible
        wait_until(lambda: backend.status().details["odom_age_s"] < 0.2, timeout_s=5.0)
        backend.reset_faults()
        assert not backend.status().faulted
    finally:
        backend.close()


def test_unreachable_rosbridge_fails_to_start() -> None:
    backend = RosBackend(RosConfig(rosbridge="ws://127.0.0.1:1", connect_timeout_s=1.0))
    with pytest.raises(BackendInitError, match="cannot reach rosbridge"):
        backend.start()


def test_connected_but_silent_robot_starts_on_hold(bridge: FakeRosbridge) -> None:
    backend = make(bridge, connect_timeout_s=0.5)
    try:
        faults = backend.status().faults
        assert "no /scan received" in faults and "no /odom received" in faults
        with pytest.raises(MotorFault):
            backend.send(Command(0.2, 0.0))
    finally:
        backend.close()


def test_subscription_of_the_wrong_type_is_refused_by_the_bridge(bridge: FakeRosbridge, robot: FakeRobot) -> None:
    bridge.advertise("/scan", "sensor_msgs/msg/PointCloud2")  # the robot's /scan is something else
    backend = make(bridge, connect_timeout_s=0.5)
    try:
        assert any(s["level"] == "error" and "/scan" in s["msg"] for s in bridge.statuses)
        assert "no /scan received" in backend.status().faults
    finally:
        backend.close()


def test_close_publishes_a_final_zero_and_leaves(bridge: FakeRosbridge, robot: FakeRobot) -> None:
    backend = make(bridge)
    backend.send(Command(0.4, 0.0))
    backend.close()
    wait_until(lambda: bridge.count("/cmd_vel") >= 2, timeout_s=5.0)
    assert cmd_vels(bridge) == [(0.4, 0.0), (0.0, 0.0)]
    wait_until(lambda: ("unadvertise", "/cmd_vel") in bridge.ops, timeout_s=5.0)
    assert ("unsubscribe", "/scan") in bridge.ops and ("unsubscribe", "/odom") in bridge.ops
    assert backend.status().state is DriveState.CLOSED


def test_person_tracks_topic_reaches_the_observation(bridge: FakeRosbridge, robot: FakeRobot) -> None:
    bridge.advertise("/people", "people_msgs/msg/People")
    backend = make(bridge, people_topic="/people", stale_after_s=HEALTHY_STALE_S)
    try:
        wait_until(lambda: bridge.subscribers("/people") == 1, timeout_s=5.0)
        for k in range(5):
            bridge.publish("/people", {
                "header": {"stamp": stamp(time.time()), "frame_id": "odom"},
                "people": [{"name": "anna", "position": {"x": 4.0 - 0.1 * k, "y": 0.5, "z": 0.0},
                            "velocity": {"x": -1.0, "y": 0.0, "z": 0.0}, "reliability": 0.9,
                            "tagnames": [], "tags": []}]})
            time.sleep(0.1)
        wait_until(lambda: backend.status().details["received"]["people"] == 5, timeout_s=5.0)
        (track,) = backend.observe().tracks
        assert track.position_W.tolist() == pytest.approx([3.6, 0.5])
        assert track.velocity_W.tolist() == pytest.approx([-1.0, 0.0])
        assert len(track.history_W) >= 4
        assert ("subscribe", "/people") in bridge.ops
    finally:
        backend.close()


WALKER = Walker(start_xy=(6.0, 0.5), velocity=(-0.5, 0.0))


def test_without_a_tracks_topic_the_lidar_tracker_finds_a_walker_in_the_scans(bridge: FakeRosbridge) -> None:
    with FakeRobot(bridge, walkers=(WALKER,)) as bot:
        backend = make(bridge, stale_after_s=HEALTHY_STALE_S)
        try:
            assert backend.config.people == "tracker"
            tracks: list[tuple] = []

            def tracked() -> bool:
                tracks.append(backend.observe().tracks)
                return len(tracks[-1]) > 0 and len(tracks) > 1

            wait_until(tracked, timeout_s=5.0)
            wait_until(lambda: backend.status().details["received"]["scan"] >= 30, timeout_s=5.0)
            (track,) = backend.observe().tracks
            walker = WALKER.at(time.monotonic() - bot.started)
            assert track.track_id == 1
            assert track.position_W.tolist() == pytest.approx(walker, abs=0.3)
            assert track.velocity_W.tolist() == pytest.approx(WALKER.velocity, abs=0.25)
            assert [s for s, _ in bridge.ops if s == "subscribe"] == ["subscribe", "subscribe"]  # scan, odom
        finally:
            backend.close()


def test_people_none_tracks_nobody_and_the_walker_stays_a_laser_hit(bridge: FakeRosbridge) -> None:
    with FakeRobot(bridge, walkers=(WALKER,)) as bot:
        backend = make(bridge, stale_after_s=HEALTHY_STALE_S, people="none")
        try:
            wait_until(lambda: backend.status().details["received"]["scan"] >= 10, timeout_s=5.0)
            obs = backend.observe()
            walker = WALKER.at(time.monotonic() - bot.started)
            assert obs.tracks == ()
            near = [p for p in obs.laser_W if math.hypot(p[0] - walker[0], p[1] - walker[1]) < 0.5]
            assert len(near) >= 2  # its returns reach the planner, as obstacles
        finally:
            backend.close()
