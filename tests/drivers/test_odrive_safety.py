"""Driver-level safety of the CAN drive, by fault injection into fake ODrive nodes.

Each layer's test injects its fault and measures the time until both axes are
stopped (IDLE, zero setpoint); the bound is the layer's detection time plus a
margin for a loaded two-core test machine.
"""

from __future__ import annotations

import dataclasses
import time

import can
import pytest

from backend import BackendInitError, BackendTimeout, MotorFault
from drivers.cansimple import AxisError, AxisState, ControlMode
from drivers.fake_odrive import FakeOdrive, FakeOdriveConfig
from drivers.faults import AxisErrorFault, BusFault, HeartbeatLost
from drivers.kinematics import command_to_motors
from drivers.odrive import OdriveBackend, OdriveConfig
from planner.state import Command
from tests.drivers.conftest import HEARTBEAT_S, wait_until

#: scheduling slack on a shared two-core machine [s]
#: Set_Input_Vel frames that may already be on their way when a fault latches (one per node)
IN_FLIGHT_FRAMES = 2


def moving_frames_after(fake: FakeOdrive, since_s: float) -> int:
    """Non-zero ``Set_Input_Vel`` frames the nodes received after ``since_s`` (monotonic)."""
    return sum(1 for t, _node, vel in fake.input_vel_log() if t >= since_s and vel != 0.0)


def both_stopped(fake: FakeOdrive) -> bool:
    return all(
        fake.axis(n).state == AxisState.IDLE and fake.axis(n).vel_setpoint_turns_s == 0.0
        for n in (0, 1)
    )


def test_start_enters_velocity_closed_loop(drive: OdriveBackend, fake: FakeOdrive) -> None:
    for node in (0, 1):
        assert fake.axis(node).state == AxisState.CLOSED_LOOP_CONTROL
        assert fake.axis(node).control_mode == ControlMode.VELOCITY_CONTROL
    status = drive.status()
    assert status.state == "ready" and not status.faulted
    assert status.details["left"]["axis_state"] == "CLOSED_LOOP_CONTROL"
    assert status.details["right"]["heartbeat_age_s"] < 3 * HEARTBEAT_S


def test_send_puts_kinematic_wheel_speeds_on_the_bus(
    drive: OdriveBackend, fake: FakeOdrive
) -> None:
    cmd = Command(0.8, -0.6)
    drive.send(cmd)
    expected = command_to_motors(cmd, drive.config.geometry)
    wait_until(lambda: fake.axis(0).vel_setpoint_turns_s != 0.0, 0.5)
    assert fake.axis(0).vel_setpoint_turns_s == pytest.approx(expected.left_turns_s, rel=1e-6)
    assert fake.axis(1).vel_setpoint_turns_s == pytest.approx(expected.right_turns_s, rel=1e-6)


def test_wheel_speed_limit_is_always_applied(drive: OdriveBackend, fake: FakeOdrive) -> None:
    limit = drive.config.geometry.max_motor_turns_s
    drive.send(Command(50.0, 10.0))
    time.sleep(0.05)
    left, right = fake.axis(0).vel_setpoint_turns_s, fake.axis(1).vel_setpoint_turns_s
    assert max(abs(left), abs(right)) == pytest.approx(limit, rel=1e-6)
    raw = command_to_motors(Command(50.0, 10.0), drive.config.geometry)
    assert left / right == pytest.approx(raw.left_turns_s / raw.right_turns_s, rel=1e-6)


def test_motor_loop_repeats_setpoint_then_drops_it(channel: str, fake: FakeOdrive) -> None:
    hold_s = 0.3
    config = OdriveConfig(channel=channel, heartbeat_period_s=HEARTBEAT_S, setpoint_hold_s=hold_s)
    with OdriveBackend(config) as drive:
        sent_at = time.monotonic()
        drive.send(Command(0.5, 0.0))
        # one command, repeated by the motor loop (its rate is `peekpass bench can`'s business)
        wait_until(lambda: sum(1 for _t, node, v in fake.input_vel_log()
                               if node == 0 and v > 0.0) >= 6, 2.0)
        # no fresh command: after the hold time the loop sends zero (and stays in closed loop)
        wait_until(lambda: fake.axis(0).vel_setpoint_turns_s == 0.0, 2.0)
        zero_at = min(
            t for t, node, v in fake.input_vel_log() if node == 0 and t > sent_at and v == 0.0
        )
        assert zero_at - sent_at >= hold_s - 0.01
        assert fake.axis(0).state == AxisState.CLOSED_LOOP_CONTROL


@pytest.mark.parametrize("node,side", [(0, "left"), (1, "right")])
def test_heartbeat_loss_stops_the_drive(
    drive: OdriveBackend, fake: FakeOdrive, node: int, side: str, record_property
) -> None:
    drive.send(Command(0.5, 0.0))
    fake.stop_heartbeats(node)
    t_stop = wait_until(lambda: both_stopped(fake), 5.0)
    record_property("time_to_stop_s", t_stop)  # figures: `peekpass bench can`
    faulted_at = time.monotonic()
    status = drive.status()
    assert status.state == "fault"
    assert any(side in f and "no heartbeat" in f for f in status.faults)
    with pytest.raises(HeartbeatLost) as info:
        drive.send(Command(0.5, 0.0))
    assert isinstance(info.value, MotorFault) and isinstance(info.value, BackendTimeout)
    drive.send(Command.stop())  # a stop is always accepted
    # latched: heartbeats coming back do not restart anything
    fake.resume_heartbeats(node)
    time.sleep(5 * HEARTBEAT_S)
    assert drive.status().faulted and both_stopped(fake)
    assert fake.axis(0).clear_errors_frames == 0
    assert moving_frames_after(fake, faulted_at) <= IN_FLIGHT_FRAMES  # nothing after the stop


def test_axis_error_latches_and_only_operator_reset_clears(
    drive: OdriveBackend, fake: FakeOdrive, record_property
) -> None:
    drive.send(Command(0.5, 0.2))
    fake.raise_axis_error(1, AxisError.MOTOR_FAILED)
    t_stop = wait_until(lambda: both_stopped(fake), 5.0)
    record_property("time_to_stop_s", t_stop)  # figures: `peekpass bench can`
    stopped_at = time.monotonic()
    status = drive.status()
    assert any("MOTOR_FAILED" in f for f in status.faults)
    assert status.details["right"]["axis_error"] == "MOTOR_FAILED"
    with pytest.raises(AxisErrorFault):
        drive.send(Command(0.5, 0.0))
    time.sleep(3 * HEARTBEAT_S)
    assert fake.axis(1).clear_errors_frames == 0  # never cleared behind the operator's back
    assert moving_frames_after(fake, stopped_at) <= IN_FLIGHT_FRAMES
    drive.reset_faults()
    assert fake.axis(1).clear_errors_frames == 1
    assert drive.status().state == "ready"
    assert fake.axis(1).state == AxisState.CLOSED_LOOP_CONTROL
    drive.send(Command(0.3, 0.0))
    wait_until(lambda: fake.axis(1).vel_setpoint_turns_s != 0.0, 0.5)


def test_reset_fails_while_the_cause_persists(drive: OdriveBackend, fake: FakeOdrive) -> None:
    fake.stop_heartbeats(0)
    wait_until(lambda: drive.status().faulted, 1.0)
    with pytest.raises(MotorFault):
        drive.reset_faults()
    assert drive.status().faulted and both_stopped(fake)


def test_can_operation_error_on_send_stops_the_drive(
    drive: OdriveBackend, fake: FakeOdrive, record_property
) -> None:
    drive.send(Command(0.5, 0.0))
    fake.jam_bus()
    start = time.monotonic()
    with pytest.raises(BusFault):
        while time.monotonic() - start < 1.0:
            drive.send(Command(0.5, 0.0))
            time.sleep(0.005)
    assert drive.status().faulted
    assert any("CAN send failed" in f for f in drive.status().faults)
    t_stop = wait_until(lambda: both_stopped(fake), 5.0) + (time.monotonic() - start)
    record_property("time_to_stop_s", t_stop)  # figures: `peekpass bench can`
    # the IDLE frames still reach the nodes here; on a dead bus their watchdog stops them
    fake.unjam_bus()
    drive.reset_faults()
    assert drive.status().state == "ready"


def test_stalled_motor_loop_goes_silent_and_the_drive_watchdog_trips(
    drive: OdriveBackend, fake: FakeOdrive, record_property
) -> None:
    drive.send(Command(0.5, 0.0))
    assert not drive._bus._periodic_tasks  # type: ignore[union-attr] - never send_periodic
    with drive._send_lock:  # the loop blocks on its next frame: the bus goes silent
        t_stop = wait_until(lambda: fake.axis(0).state == AxisState.IDLE, 5.0)
    record_property("time_to_stop_s", t_stop)  # figures: `peekpass bench can`
    # it was the drive's own watchdog, never fed by a periodic task, that stopped it
    assert t_stop >= fake.config.watchdog_timeout_s - 0.05
    assert fake.axis(0).error & AxisError.WATCHDOG_TIMER_EXPIRED
    wait_until(lambda: any("WATCHDOG_TIMER_EXPIRED" in f for f in drive.status().faults), 1.0)


def test_close_leaves_both_axes_idle(fake: FakeOdrive, drive_config: OdriveConfig) -> None:
    drive = OdriveBackend(drive_config)
    drive.start()
    drive.send(Command(0.5, 0.0))
    drive.close()
    wait_until(lambda: both_stopped(fake), 0.5)
    assert drive.status().state == "closed"


def test_start_without_nodes_fails_clearly(channel: str) -> None:
    config = OdriveConfig(channel=channel, heartbeat_period_s=HEARTBEAT_S, startup_timeout_s=0.1)
    with pytest.raises(BackendInitError, match="no heartbeat from node 0, node 1"):
        OdriveBackend(config).start()


def test_start_with_an_axis_error_stays_idle_and_faulted(
    fake: FakeOdrive, drive_config: OdriveConfig
) -> None:
    fake.raise_axis_error(0, AxisError.ENCODER_FAILED)
    time.sleep(2 * HEARTBEAT_S)
    with OdriveBackend(drive_config) as drive:
        assert drive.status().state == "fault"
        time.sleep(0.05)
        assert fake.axis(1).state == AxisState.IDLE
        drive.reset_faults()
        assert drive.status().state == "ready"


def test_reset_does_not_resume_the_command_from_before_the_fault(
    drive: OdriveBackend, fake: FakeOdrive
) -> None:
    drive.send(Command(0.5, 0.0))
    wait_until(lambda: fake.axis(0).vel_setpoint_turns_s > 0.0, 0.5)
    fake.raise_axis_error(0, AxisError.ENCODER_FAILED)
    wait_until(lambda: both_stopped(fake), 1.0)
    drive.reset_faults()  # well within the setpoint hold time of the last command
    time.sleep(0.1)
    for node in (0, 1):
        assert fake.axis(node).state == AxisState.CLOSED_LOOP_CONTROL
        assert fake.axis(node).vel_setpoint_turns_s == 0.0


def test_can_error_frames_are_counted_never_read_as_data(channel: str, fake_config: FakeOdriveConfig) -> None:
    """Its own drive and nodes, with heartbeat-loss and watchdog times of 2 s: the fixtures' 0.15 s
    and 0.2 s latched a heartbeat loss when the test process was stalled 0.48 s (fc21), which
    says nothing of error frames; the frames' effect, a node read as UNDEFINED, is checked the same."""
    relaxed = dataclasses.replace(fake_config, watchdog_timeout_s=2.0)
    config = OdriveConfig(channel=channel, heartbeat_period_s=HEARTBEAT_S, startup_timeout_s=1.0,
                          heartbeat_loss_periods=2.0 / HEARTBEAT_S)
    with FakeOdrive(channel, (0, 1), relaxed) as fake, OdriveBackend(config) as drive:
        node0_heartbeat_id = 0x001  # (node 0 << 5) | Heartbeat: an error frame with this id and
        # all-zero data would read as "node 0: no error, state UNDEFINED" (left closed loop)
        with can.Bus(interface="virtual", channel=channel) as bus:
            for _ in range(5):
                bus.send(can.Message(arbitration_id=node0_heartbeat_id, is_error_frame=True,
                                     is_extended_id=False, data=bytes(8)))
        time.sleep(4 * HEARTBEAT_S)  # a few real heartbeats later: nothing latched
        status = drive.status()
        assert status.faults == ()
        assert status.details["left"]["axis_state"] == "CLOSED_LOOP_CONTROL"
        assert fake.axis(0).state == AxisState.CLOSED_LOOP_CONTROL
        assert status.details["error_frames"] == 5
