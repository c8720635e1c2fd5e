"""CAN Simple frames against the vendor's DBC (cantools), and id arithmetic."""

from __future__ import annotations

import math
from pathlib import Path

import can
import cantools
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers import cansimple as cs

floats32 = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, width=32)
nodes = st.integers(min_value=0, max_value=cs.MAX_NODE_ID)


@pytest.fixture
def dbc(shared_dir: Path) -> cantools.database.can.Database:
    path = shared_dir / "reference" / "odrive-cansimple.dbc"
    if not path.is_file():
        pytest.skip("the vendor DBC is not in ../shared/reference")
    return cantools.database.load_file(str(path))


# the DBC fixture is read-only, so reusing it across hypothesis examples is safe
dbc_settings = settings(
    suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=50
)


def decode(dbc: cantools.database.can.Database, msg: can.Message) -> tuple[int, dict]:
    """Node id and DBC-decoded signals (DBC frame ids are the bare command ids)."""
    node, cmd = cs.split_id(msg.arbitration_id)
    return node, dbc.decode_message(cmd, bytes(msg.data))


def test_arbitration_id_puts_node_in_top_six_bits() -> None:
    assert cs.arbitration_id(1, cs.CmdId.SET_INPUT_VEL) == 0x02D
    assert cs.arbitration_id(0, cs.CmdId.HEARTBEAT) == 0x001
    assert cs.arbitration_id(63, cs.CmdId.CLEAR_ERRORS) == 0x7F8
    assert cs.split_id(0x7F8) == (63, 0x18)
    with pytest.raises(ValueError):
        cs.arbitration_id(64, 1)
    with pytest.raises(ValueError):
        cs.arbitration_id(0, 32)


@given(node=nodes, cmd=st.integers(min_value=0, max_value=31))
def test_split_inverts_arbitration_id(node: int, cmd: int) -> None:
    arb = cs.arbitration_id(node, cmd)
    assert arb < 0x800
    assert cs.split_id(arb) == (node, cmd)


def test_command_ids_match_dbc(dbc: cantools.database.can.Database) -> None:
    for cmd in cs.CmdId:
        if cmd in (cs.CmdId.ESTOP, cs.CmdId.CLEAR_ERRORS):
            continue  # not in the vendor DBC
        message = dbc.get_message_by_frame_id(int(cmd))
        assert message.name.lower().replace("_", "") == cmd.name.lower().replace("_", "")


def test_frames_are_standard_id_and_dbc_length(dbc: cantools.database.can.Database) -> None:
    for msg in (
        cs.set_input_vel(0, 1.0),
        cs.set_axis_state(0, cs.AxisState.IDLE),
        cs.set_controller_mode(0, cs.ControlMode.VELOCITY_CONTROL, cs.InputMode.PASSTHROUGH),
        cs.heartbeat(0, 0, cs.AxisState.IDLE),
        cs.encoder_estimates(0, 0.0, 0.0),
    ):
        assert not msg.is_extended_id
        assert msg.dlc == dbc.get_message_by_frame_id(cs.split_id(msg.arbitration_id)[1]).length
    assert cs.clear_errors(3).dlc == 0


@dbc_settings
@given(node=nodes, vel=floats32, torque=floats32)
def test_set_input_vel_decodes_with_dbc(dbc, node: int, vel: float, torque: float) -> None:
    got_node, sig = decode(dbc, cs.set_input_vel(node, vel, torque))
    assert got_node == node
    assert sig["Input_Vel"] == pytest.approx(vel, rel=1e-6, abs=1e-6)
    assert sig["Input_Torque_FF"] == pytest.approx(torque, rel=1e-6, abs=1e-6)


@dbc_settings
@given(node=nodes, state=st.sampled_from(list(cs.AxisState)))
def test_set_axis_state_decodes_with_dbc(dbc, node: int, state: cs.AxisState) -> None:
    got_node, sig = decode(dbc, cs.set_axis_state(node, state))
    assert (got_node, sig["Axis_Requested_State"]) == (node, int(state))


def test_set_controller_mode_decodes_with_dbc(dbc) -> None:
    msg = cs.set_controller_mode(5, cs.ControlMode.VELOCITY_CONTROL, cs.InputMode.VEL_RAMP)
    _, sig = decode(dbc, msg)
    assert sig["Control_Mode"] == 2
    assert sig["Input_Mode"] == 2
    assert cs.decode_set_controller_mode(msg) == (2, 2)


@dbc_settings
@given(
    node=nodes,
    error=st.integers(min_value=0, max_value=2**32 - 1),
    state=st.sampled_from(list(cs.AxisState)),
)
def test_heartbeat_both_ways(dbc, node: int, error: int, state: cs.AxisState) -> None:
    _, sig = decode(dbc, cs.heartbeat(node, error, state))
    assert (sig["Axis_Error"], sig["Axis_State"]) == (error, int(state))
    data = dbc.encode_message(
        int(cs.CmdId.HEARTBEAT), {"Axis_Error": error, "Axis_State": int(state)}
    )
    beat = cs.decode_heartbeat(
        can.Message(arbitration_id=cs.arbitration_id(node, 1), data=data, is_extended_id=False)
    )
    assert (beat.axis_error, beat.axis_state) == (error, int(state))


@dbc_settings
@given(pos=floats32, vel=floats32)
def test_encoder_estimates_both_ways(dbc, pos: float, vel: float) -> None:
    _, sig = decode(dbc, cs.encoder_estimates(2, pos, vel))
    assert sig["Pos_Estimate"] == pytest.approx(pos, rel=1e-6, abs=1e-6)
    assert sig["Vel_Estimate"] == pytest.approx(vel, rel=1e-6, abs=1e-6)
    data = dbc.encode_message(
        int(cs.CmdId.GET_ENCODER_ESTIMATES), {"Pos_Estimate": pos, "Vel_Estimate": vel}
    )
    est = cs.decode_encoder_estimates(
        can.Message(arbitration_id=0x49, data=data, is_extended_id=False)
    )
    assert math.isclose(est.pos_turns, pos, rel_tol=1e-6, abs_tol=1e-6)
    assert math.isclose(est.vel_turns_s, vel, rel_tol=1e-6, abs_tol=1e-6)


def test_input_vel_from_dbc_decodes_with_ours(dbc) -> None:
    data = dbc.encode_message(
        int(cs.CmdId.SET_INPUT_VEL), {"Input_Vel": -2.5, "Input_Torque_FF": 0.0}
    )
    msg = can.Message(
        arbitration_id=cs.arbitration_id(1, cs.CmdId.SET_INPUT_VEL), data=data, is_extended_id=False
    )
    assert cs.decode_set_input_vel(msg) == (-2.5, 0.0)


def test_short_frame_is_rejected() -> None:
    msg = can.Message(arbitration_id=0x001, data=b"\x00\x01", is_extended_id=False)
    with pytest.raises(cs.FrameError):
        cs.decode_heartbeat(msg)


def test_axis_error_names() -> None:
    assert cs.describe_axis_error(0) == "NONE"
    code = int(cs.AxisError.MOTOR_FAILED | cs.AxisError.WATCHDOG_TIMER_EXPIRED)
    assert cs.describe_axis_error(code) == "MOTOR_FAILED|WATCHDOG_TIMER_EXPIRED"
    assert "0x4" in cs.describe_axis_error(0x4)
