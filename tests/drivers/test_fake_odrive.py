"""The fake ODrive answers CAN Simple like the firmware: rates, states, dynamics, watchdog, faults."""

from __future__ import annotations

import math
import time

import can
import pytest

from drivers import cansimple as cs
from drivers.cansimple import AxisError, AxisState
from drivers.fake_odrive import FakeOdrive
from tests.drivers.conftest import HEARTBEAT_S, wait_until


@pytest.fixture
def host(channel: str):
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield bus
    bus.shutdown()


def collect(bus: can.BusABC, seconds: float) -> list[can.Message]:
    frames, end = [], time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None:
            frames.append(msg)
    return frames


def test_heartbeats_and_encoder_estimates_at_their_rates(
    fake: FakeOdrive, host: can.BusABC
) -> None:
    frames = collect(host, 0.4)
    beats = [f for f in frames if cs.split_id(f.arbitration_id) == (1, cs.CmdId.HEARTBEAT)]
    encoders = [
        f for f in frames if cs.split_id(f.arbitration_id) == (1, cs.CmdId.GET_ENCODER_ESTIMATES)
    ]
    # 0.4 s of heartbeats and 10 ms encoder estimates: allow for a loaded test machine
    expected_beats = 0.4 / HEARTBEAT_S
    assert 0.6 * expected_beats <= len(beats) <= expected_beats + 2
    assert 25 <= len(encoders) <= 42
    beat = cs.decode_heartbeat(beats[-1])
    assert (beat.axis_error, beat.axis_state) == (0, AxisState.IDLE)


def test_closed_loop_velocity_follows_first_order_response(
    fake: FakeOdrive, host: can.BusABC
) -> None:
    host.send(cs.set_controller_mode(0, cs.ControlMode.VELOCITY_CONTROL, cs.InputMode.PASSTHROUGH))
    host.send(cs.set_axis_state(0, AxisState.CLOSED_LOOP_CONTROL))
    wait_until(lambda: fake.axis(0).state == AxisState.CLOSED_LOOP_CONTROL, 1.0)
    start = time.monotonic()
    while time.monotonic() - start < 0.15:  # keep the watchdog fed
        host.send(cs.set_input_vel(0, 2.0))
        time.sleep(0.01)
    snap = fake.axis(0)
    tau = fake.config.velocity_tau_s
    assert snap.vel_setpoint_turns_s == 2.0
    # after ~3 tau the response is within a few percent of the setpoint, below it
    assert 2.0 * (1 - math.exp(-2.0)) < snap.vel_turns_s < 2.0
    assert snap.pos_turns > 0.0
    assert fake.axis(1).vel_turns_s == 0.0  # the other axis was not addressed
    assert tau > 0


def test_watchdog_trips_when_commands_stop(fake: FakeOdrive, host: can.BusABC) -> None:
    host.send(cs.set_axis_state(1, AxisState.CLOSED_LOOP_CONTROL))
    host.send(cs.set_input_vel(1, 1.0))
    wait_until(lambda: fake.axis(1).state == AxisState.CLOSED_LOOP_CONTROL, 1.0)
    elapsed = wait_until(lambda: fake.axis(1).state == AxisState.IDLE, 1.0)
    assert fake.axis(1).error & AxisError.WATCHDOG_TIMER_EXPIRED
    assert elapsed >= fake.config.watchdog_timeout_s - 0.05


def test_closed_loop_is_refused_while_an_error_is_active(
    fake: FakeOdrive, host: can.BusABC
) -> None:
    fake.raise_axis_error(0, AxisError.ENCODER_FAILED)
    host.send(cs.set_axis_state(0, AxisState.CLOSED_LOOP_CONTROL))
    time.sleep(0.05)
    assert fake.axis(0).state == AxisState.IDLE
    assert fake.axis(0).error & AxisError.INVALID_STATE
    host.send(cs.clear_errors(0))
    wait_until(lambda: fake.axis(0).error == 0, 1.0)
    host.send(cs.set_axis_state(0, AxisState.CLOSED_LOOP_CONTROL))
    wait_until(lambda: fake.axis(0).state == AxisState.CLOSED_LOOP_CONTROL, 1.0)


def test_axis_error_shows_in_the_next_heartbeat(fake: FakeOdrive, host: can.BusABC) -> None:
    fake.raise_axis_error(1, AxisError.MOTOR_FAILED)
    frames = collect(host, 3 * HEARTBEAT_S)
    beats = [
        cs.decode_heartbeat(f)
        for f in frames
        if cs.split_id(f.arbitration_id) == (1, cs.CmdId.HEARTBEAT)
    ]
    assert beats and beats[-1].axis_error == AxisError.MOTOR_FAILED
    assert beats[-1].axis_state == AxisState.IDLE


def test_stopped_heartbeats_go_silent_and_resume(fake: FakeOdrive, host: can.BusABC) -> None:
    fake.stop_heartbeats(0)
    collect(host, 0.03)  # drain what was in flight
    frames = collect(host, 3 * HEARTBEAT_S)
    ids = {cs.split_id(f.arbitration_id) for f in frames}
    assert (0, cs.CmdId.HEARTBEAT) not in ids
    assert (1, cs.CmdId.HEARTBEAT) in ids
    assert (0, cs.CmdId.GET_ENCODER_ESTIMATES) in ids
    fake.resume_heartbeats(0)
    ids = {cs.split_id(f.arbitration_id) for f in collect(host, 3 * HEARTBEAT_S)}
    assert (0, cs.CmdId.HEARTBEAT) in ids


def test_dropped_frames_thin_the_traffic(fake: FakeOdrive, host: can.BusABC) -> None:
    fake.drop_frames(1.0)
    collect(host, 0.03)
    assert collect(host, 0.1) == []
    host.send(cs.set_axis_state(0, AxisState.CLOSED_LOOP_CONTROL))
    time.sleep(0.05)
    assert fake.axis(0).state == AxisState.IDLE  # the request was lost
    fake.drop_frames(0.0)
    assert collect(host, 0.05)


def test_jammed_bus_raises_can_operation_error_on_send(fake: FakeOdrive, host: can.BusABC) -> None:
    fake.jam_bus()
    time.sleep(0.03)  # one frame of traffic fills the jam
    with pytest.raises(can.CanOperationError):
        host.send(cs.set_input_vel(0, 0.0), timeout=0.001)
    fake.unjam_bus()
    host.send(cs.set_input_vel(0, 0.0), timeout=0.001)
