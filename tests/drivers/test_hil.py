"""Hardware in the loop: the CAN drive's pose from odometry inside the simulated hallway."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import pytest

from backend import BackendError
from drivers.odrive import OdriveBackend, OdriveConfig
from drivers.odrive_config import config_from_settings
from drivers.world import OpenFloorWorld
from planner.state import Command
from tests.drivers.conftest import HEARTBEAT_S

sim_backend = pytest.importorskip("sim.backend")


def drive_forward(backend: OdriveBackend, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        backend.send(Command(0.6, 0.0))
        backend.advance(0.05)
        time.sleep(0.05)


def test_world_sees_the_robot_where_odometry_puts_it(channel: str) -> None:
    world = sim_backend.SimBackend("hallway-25", seed=1)
    start = world.observe().robot
    config = OdriveConfig(channel=channel, fake_odrive=True, heartbeat_period_s=HEARTBEAT_S)
    with OdriveBackend(config, world=world) as drive:
        obs = drive.observe()
        assert (obs.robot.x_m, obs.robot.y_m) == pytest.approx((start.x_m, start.y_m), abs=1e-3)
        drive_forward(drive, 0.6)
        obs = drive.observe()
        assert obs.robot.x_m > start.x_m + 0.15
        # the simulator senses from the odometry pose, not from its own robot model
        assert world.robot_state.x_m == pytest.approx(obs.robot.x_m)
        assert drive.truth() is not None and drive.hallway_length_m == pytest.approx(25.0)


def test_reset_respawns_the_world_around_the_robot(channel: str) -> None:
    world = sim_backend.SimBackend("hallway-25", seed=1)
    start = world.observe().robot
    config = OdriveConfig(channel=channel, fake_odrive=True, heartbeat_period_s=HEARTBEAT_S)
    with OdriveBackend(config, world=world) as drive:
        drive_forward(drive, 0.5)
        drive.send(Command.stop())
        assert drive.observe().robot.x_m > start.x_m + 0.1
        # let the wheels come to rest first: roll-out after the reset would move the new pose
        deadline = time.monotonic() + 2.0
        while abs(drive.observe().robot.v_mps) > 0.005 and time.monotonic() < deadline:
            drive.send(Command.stop())
            drive.advance(0.05)
            time.sleep(0.05)
        drive.reset(seed=2)
        time.sleep(0.05)  # the next encoder frames re-anchor odometry
        obs = drive.observe()
        assert obs.robot.x_m == pytest.approx(start.x_m, abs=0.02)
        assert obs.time_s == pytest.approx(0.0)
        assert drive.seed == 2


def test_without_a_simulator_the_drive_runs_on_an_open_floor(channel: str) -> None:
    config = OdriveConfig(channel=channel, fake_odrive=True, heartbeat_period_s=HEARTBEAT_S)
    with OdriveBackend(config, world=OpenFloorWorld()) as drive:
        obs = drive.observe()
        assert obs.tracks == () and not obs.static_occupied.any() and obs.visible.all()
        assert drive.truth() is None and drive.metrics() == {}
        drive.set_goal((5.0, 0.0))  # harmless without a simulator
        with pytest.raises(BackendError, match="no simulated world"):
            drive.reset()


def test_config_from_settings_reads_app_names() -> None:
    settings = SimpleNamespace(
        can_interface="socketcan",
        can_channel="can0",
        can_bitrate=250_000,
        odrive_left_node=3,
        odrive_right_node=4,
        wheel_radius_m=0.1,
        track_width_m=0.6,
        gear_ratio=5.0,
        left_sign=-1,
        right_sign=1,
        fake_odrive=False,
    )
    cfg = config_from_settings(settings)
    assert (cfg.interface, cfg.channel, cfg.bitrate) == ("socketcan", "can0", 250_000)
    assert (cfg.left_node, cfg.right_node) == (3, 4)
    assert cfg.geometry.gear_ratio == 5.0 and cfg.geometry.left_sign == -1
    assert cfg.motor_thread_priority == 0
    fake = config_from_settings(SimpleNamespace(**{**vars(settings), "fake_odrive": True}))
    assert fake.interface == "virtual" and fake.fake_odrive  # fake nodes live on the virtual bus


def test_config_is_validated() -> None:
    with pytest.raises(ValueError):
        OdriveConfig(left_node=1, right_node=1)
    with pytest.raises(ValueError):
        OdriveConfig(left_node=64)
    with pytest.raises(ValueError):
        OdriveConfig(interface="socketcan", fake_odrive=True)
    with pytest.raises(ValueError):
        OdriveConfig(motor_thread_priority=100)
    assert math.isclose(OdriveConfig(heartbeat_period_s=0.1).heartbeat_timeout_s, 0.3)
