"""The app's loop on the ``ros`` backend: one ``/cmd_vel`` per tick through the governor; holds as on CAN.

The runtime is built from the settings (``PEEKPASS_BACKEND=ros``) against the
test rosbridge server and its simulated robot (``tests/drivers/fake_rosbridge.py``),
and ticked by hand: every tick publishes exactly one twist; a stale scan shows
as a drive fault, holds the governor and publishes one zero, then nothing; the
operator's reset (``POST /api/estop/reset``) and resume (``POST /api/mode``)
bring commands back, and neither alone restarts the planner's motion.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.runtime.loop import Runtime
from drivers.ros.backend import RosBackend
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner
from tests.drivers.conftest import wait_until
from tests.drivers.fake_rosbridge import FakeRobot, FakeRosbridge


@pytest.fixture
def robot() -> Iterator[tuple[FakeRosbridge, FakeRobot]]:
    with FakeRosbridge() as bridge, FakeRobot(bridge) as bot:
        yield bridge, bot


@pytest.fixture
def runtime(robot: tuple[FakeRosbridge, FakeRobot]) -> Iterator[Runtime]:
    bridge, _ = robot
    # a 2 s stale limit: a tick of the whole app (planner warm-up, frame encoding) on a loaded
    # 2-core machine must not trip it by accident; the hold test waits for it
    rt = Runtime(fast_settings(backend="ros", ros_rosbridge=bridge.url, ros_stale_after_s=2.0, demo=False,
                               realtime=False),
                 planner=GoalPlanner(speed_mps=0.4))
    rt.backend.start()
    rt.add_mission(3.0, 0.0, 0.3)
    yield rt
    rt.backend.close()


def test_every_tick_publishes_one_governed_twist(robot: tuple[FakeRosbridge, FakeRobot], runtime: Runtime) -> None:
    bridge, _ = robot
    assert isinstance(runtime.backend, RosBackend)
    snapshots = [runtime.tick() for _ in range(12)]
    wait_until(lambda: bridge.count("/cmd_vel") >= 12, timeout_s=5.0)
    assert bridge.count("/cmd_vel") == 12
    sent = [s.decision.command.v_mps for s in snapshots if s.decision is not None]
    published = [m["linear"]["x"] for _, m in bridge.received["/cmd_vel"]]
    assert len(sent) == 12 and published == sent  # what the governor sent, tick by tick, in order
    assert published[-1] > 0.0


def test_a_stale_scan_holds_until_reset_and_resume(robot: tuple[FakeRosbridge, FakeRobot], runtime: Runtime) -> None:
    bridge, bot = robot
    for _ in range(3):
        runtime.tick()
    wait_until(lambda: bridge.count("/cmd_vel") >= 3, timeout_s=5.0)
    bot.paused.add("/scan")
    wait_until(lambda: runtime.backend.status().faulted, timeout_s=10.0)
    held = [runtime.tick() for _ in range(5)]
    assert all(any("stale /scan" in f for f in s.faults) for s in held)
    assert runtime.governor.on_hold and held[-1].drive.state.value == "fault"
    wait_until(lambda: bridge.count("/cmd_vel") >= 4, timeout_s=5.0)
    assert [m["linear"]["x"] for _, m in bridge.received["/cmd_vel"][3:]] == [0.0]  # one zero, then silence
    bot.paused.discard("/scan")
    wait_until(lambda: runtime.backend.status().details["scan_age_s"] < 0.2, timeout_s=5.0)
    runtime.tick()
    assert runtime.governor.on_hold  # fresh data resumes nothing
    runtime.reset_estop()
    assert not runtime.backend.status().faulted and runtime.governor.on_hold
    runtime.tick()
    runtime.set_mode("auto")
    assert not runtime.governor.on_hold
    for _ in range(5):
        runtime.tick()
    wait_until(lambda: any(m["linear"]["x"] > 0 for _, m in bridge.received["/cmd_vel"][5:]), timeout_s=5.0)


def test_serve_flags_set_the_ros_settings() -> None:
    from app.cli import build_parser
    from app.web.server import settings_from_args
    from experiments.errors import UsageError

    args = build_parser().parse_args(["serve", "--backend", "ros", "--rosbridge", "ws://robot.lab:9091",
                                      "--distro", "jazzy"])
    settings = settings_from_args(args)
    assert (settings.backend, settings.ros_rosbridge, settings.ros_distro) == ("ros", "ws://robot.lab:9091", "jazzy")
    assert settings.ros_people == "tracker" and RosBackend.from_settings(settings).config.people == "tracker"
    args = build_parser().parse_args(["serve", "--backend", "ros", "--people", "none"])
    settings = settings_from_args(args)
    assert settings.ros_people == "none" and RosBackend.from_settings(settings).config.people == "none"
    with pytest.raises(UsageError, match="--rosbridge"):
        settings_from_args(build_parser().parse_args(["serve", "--backend", "ros", "--rosbridge", "robot:9090"]))


def test_the_running_loop_publishes_once_per_tick(robot: tuple[FakeRosbridge, FakeRobot]) -> None:
    """The loop thread at its tick rate: as many twists on /cmd_vel as ticks, then the stop and close zeros."""
    bridge, bot = robot
    rt = Runtime(fast_settings(backend="ros", ros_rosbridge=bridge.url, ros_stale_after_s=2.0, demo=False,
                               tick_hz=20.0), planner=GoalPlanner(speed_mps=0.4))
    rt.start()
    try:
        rt.add_mission(3.0, 0.0, 0.3)
        wait_until(lambda: rt.snapshot.seq >= 30, timeout_s=30.0)
    finally:
        rt.stop()
    ticks = rt.snapshot.seq
    wait_until(lambda: bridge.count("/cmd_vel") >= ticks + 2, timeout_s=5.0)
    published = [m["linear"]["x"] for _, m in bridge.received["/cmd_vel"]]
    assert len(published) == ticks + 2 and published[-2:] == [0.0, 0.0]  # runtime.stop(), then close()
    assert max(published) > 0.0 and bot.x > 0.0
