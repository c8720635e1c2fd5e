"""ODrive "CAN Simple" protocol: ids, enums and frame encode/decode.

The robot of Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", is a differential-drive
base; its wheels are driven here by ODrive motor controllers spoken to with the
ODrive CAN Simple protocol (ODrive firmware 0.5.x documentation, "CAN
Protocol"):

- standard 11-bit arbitration ids: ``node_id << 5 | cmd_id`` (node ids 0..63,
  command ids 0..31);
- payloads are little-endian; floats are IEEE-754 single precision;
- every frame below carries 8 data bytes (unused bytes are zero), except the
  zero-length commands (``Clear_Errors``, ``Reboot``, ``Start_Anticogging``).

Only the messages the drive needs are encoded here; the layouts follow the
vendor's CAN Simple DBC (checked against it in ``tests/drivers``). This module
is pure: it builds and parses ``can.Message`` objects and never touches a bus.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

import can

NODE_ID_BITS = 6
"""Bits of the node id in the 11-bit arbitration id."""
CMD_ID_BITS = 5
"""Bits of the command id in the 11-bit arbitration id."""
MAX_NODE_ID = (1 << NODE_ID_BITS) - 1
"""Largest valid node id (63)."""
FRAME_DLC = 8
"""Data length of every non-empty CAN Simple frame [bytes]."""


class CmdId(IntEnum):
    """CAN Simple command ids (low 5 bits of the arbitration id)."""

    HEARTBEAT = 0x01
    ESTOP = 0x02
    GET_MOTOR_ERROR = 0x03
    GET_ENCODER_ERROR = 0x04
    SET_AXIS_NODE_ID = 0x06
    SET_AXIS_STATE = 0x07
    GET_ENCODER_ESTIMATES = 0x09
    SET_CONTROLLER_MODE = 0x0B
    SET_INPUT_POS = 0x0C
    SET_INPUT_VEL = 0x0D
    SET_INPUT_TORQUE = 0x0E
    SET_LIMITS = 0x0F
    REBOOT = 0x16
    GET_VBUS_VOLTAGE = 0x17
    CLEAR_ERRORS = 0x18


class AxisState(IntEnum):
    """ODrive axis states (``AXIS_STATE_*``)."""

    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8


class ControlMode(IntEnum):
    """ODrive controller control modes (``CONTROL_MODE_*``)."""

    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(IntEnum):
    """ODrive controller input modes (``INPUT_MODE_*``)."""

    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2


class AxisError(IntFlag):
    """ODrive 0.5.x axis error bits (``AXIS_ERROR_*``), as sent in the heartbeat."""

    NONE = 0
    INVALID_STATE = 0x1
    MOTOR_FAILED = 0x40
    SENSORLESS_ESTIMATOR_FAILED = 0x80
    ENCODER_FAILED = 0x100
    CONTROLLER_FAILED = 0x200
    WATCHDOG_TIMER_EXPIRED = 0x800
    MIN_ENDSTOP_PRESSED = 0x1000
    MAX_ENDSTOP_PRESSED = 0x2000
    ESTOP_REQUESTED = 0x4000
    HOMING_WITHOUT_ENDSTOP = 0x20000
    OVER_TEMP = 0x40000
    UNKNOWN_POSITION = 0x80000


def describe_axis_error(code: int) -> str:
    """Readable names of the set bits of an axis error code, e.g. ``"MOTOR_FAILED"``."""
    if code == 0:
        return "NONE"
    names = [flag.name for flag in AxisError if flag and code & flag and flag.name]
    unknown = code & ~sum(int(flag) for flag in AxisError)
    if unknown:
        names.append(f"0x{unknown:x}")
    return "|".join(names)


def state_name(state: int) -> str:
    """Name of an axis state, or its number when unknown."""
    try:
        return AxisState(state).name
    except ValueError:
        return str(state)


# -- arbitration ids --------------------------------------------------------
def arbitration_id(node_id: int, cmd_id: int) -> int:
    """The 11-bit id ``node_id << 5 | cmd_id``.

    Raises: ValueError for a node id outside 0..63 or a command id outside 0..31.
    """
    if not 0 <= node_id <= MAX_NODE_ID:
        raise ValueError(f"node id must be in 0..{MAX_NODE_ID}, got {node_id}")
    if not 0 <= cmd_id < (1 << CMD_ID_BITS):
        raise ValueError(f"command id must be in 0..31, got {cmd_id}")
    return (node_id << CMD_ID_BITS) | cmd_id


def split_id(arb_id: int) -> tuple[int, int]:
    """``(node_id, cmd_id)`` of an 11-bit arbitration id."""
    return (arb_id >> CMD_ID_BITS) & MAX_NODE_ID, arb_id & ((1 << CMD_ID_BITS) - 1)


def _frame(node_id: int, cmd: CmdId, data: bytes) -> can.Message:
    return can.Message(
        arbitration_id=arbitration_id(node_id, cmd),
        is_extended_id=False,
        data=data,
        dlc=len(data),
    )


# -- host -> drive ----------------------------------------------------------
def set_axis_state(node_id: int, state: AxisState) -> can.Message:
    """``Set_Axis_State``: uint32 requested state at byte 0."""
    return _frame(node_id, CmdId.SET_AXIS_STATE, struct.pack("<II", int(state), 0))


def set_controller_mode(node_id: int, control: ControlMode, input_mode: InputMode) -> can.Message:
    """``Set_Controller_Mode``: uint32 control mode at byte 0, uint32 input mode at byte 4."""
    return _frame(
        node_id, CmdId.SET_CONTROLLER_MODE, struct.pack("<II", int(control), int(input_mode))
    )


def set_input_vel(node_id: int, vel_turns_s: float, torque_ff_nm: float = 0.0) -> can.Message:
    """``Set_Input_Vel``: float velocity [turn/s] at byte 0, float torque feed-forward [Nm] at byte 4."""
    return _frame(node_id, CmdId.SET_INPUT_VEL, struct.pack("<ff", vel_turns_s, torque_ff_nm))


def clear_errors(node_id: int) -> can.Message:
    """``Clear_Errors``: no payload."""
    return _frame(node_id, CmdId.CLEAR_ERRORS, b"")


# -- drive -> host ----------------------------------------------------------
def heartbeat(node_id: int, axis_error: int, axis_state: AxisState) -> can.Message:
    """``Heartbeat``: uint32 axis error at byte 0, uint32 axis state at byte 4."""
    return _frame(node_id, CmdId.HEARTBEAT, struct.pack("<II", axis_error, int(axis_state)))


def encoder_estimates(node_id: int, pos_turns: float, vel_turns_s: float) -> can.Message:
    """``Get_Encoder_Estimates``: float position [turn] at byte 0, float velocity [turn/s] at byte 4."""
    return _frame(node_id, CmdId.GET_ENCODER_ESTIMATES, struct.pack("<ff", pos_turns, vel_turns_s))


# -- decoding ---------------------------------------------------------------
@dataclass(frozen=True)
class Heartbeat:
    """A decoded heartbeat."""

    axis_error: int
    axis_state: int


@dataclass(frozen=True)
class EncoderEstimates:
    """Decoded encoder estimates: position [turn] and velocity [turn/s] of the motor."""

    pos_turns: float
    vel_turns_s: float


class FrameError(ValueError):
    """A frame's payload is too short for its command."""


def _payload(msg: can.Message, size: int) -> bytes:
    data = bytes(msg.data)
    if len(data) < size:
        raise FrameError(f"frame 0x{msg.arbitration_id:03x} has {len(data)} bytes, needs {size}")
    return data[:size]


def decode_heartbeat(msg: can.Message) -> Heartbeat:
    """Parse a ``Heartbeat`` payload. Raises: FrameError."""
    error, state = struct.unpack("<II", _payload(msg, 8))
    return Heartbeat(axis_error=error, axis_state=state)


def decode_encoder_estimates(msg: can.Message) -> EncoderEstimates:
    """Parse a ``Get_Encoder_Estimates`` payload. Raises: FrameError."""
    pos, vel = struct.unpack("<ff", _payload(msg, 8))
    return EncoderEstimates(pos_turns=pos, vel_turns_s=vel)


def decode_set_axis_state(msg: can.Message) -> int:
    """Requested state of a ``Set_Axis_State`` frame. Raises: FrameError."""
    (state,) = struct.unpack("<I", _payload(msg, 4))
    return int(state)


def decode_set_controller_mode(msg: can.Message) -> tuple[int, int]:
    """``(control_mode, input_mode)`` of a ``Set_Controller_Mode`` frame. Raises: FrameError."""
    control, input_mode = struct.unpack("<II", _payload(msg, 8))
    return int(control), int(input_mode)


def decode_set_input_vel(msg: can.Message) -> tuple[float, float]:
    """``(vel_turns_s, torque_ff_nm)`` of a ``Set_Input_Vel`` frame. Raises: FrameError."""
    vel, torque = struct.unpack("<ff", _payload(msg, 8))
    return float(vel), float(torque)
