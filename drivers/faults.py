"""Driver-level safety faults of the CAN drive, and the errors that report them.

The fast robot of Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", drives close to
people, so the drive itself stops on any sign that it is not in control,
below the app's governor and independent of it:

- heartbeat loss: a node silent for more than N heartbeat periods;
- axis error: any error bit in a node's heartbeat (latched);
- unexpected state: a node that leaves closed-loop control on its own;
- bus error: ``can.CanOperationError`` while sending.

Every fault is latched until an explicit operator reset (``reset_faults()``,
which sends ``Clear_Errors``); nothing restarts the motors on its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from backend import BackendError, BackendTimeout, MotorFault


class FaultKind(StrEnum):
    """Which safety layer raised a fault."""

    HEARTBEAT_LOST = "heartbeat_lost"
    AXIS_ERROR = "axis_error"
    LEFT_CLOSED_LOOP = "left_closed_loop"
    BUS_ERROR = "bus_error"


@dataclass(frozen=True)
class Fault:
    """One latched fault.

    Attributes:
        kind: the safety layer that raised it.
        side: ``"left"``, ``"right"`` or ``"bus"``.
        reason: a sentence for operators.
        at_s: monotonic time when it latched [s].
    """

    kind: FaultKind
    side: str
    reason: str
    at_s: float


class DriveFault(MotorFault):
    """The drive is stopped by a latched fault; ``reset_faults()`` clears it.

    Attributes:
        faults: the latched faults, oldest first.
    """

    def __init__(self, faults: tuple[Fault, ...]) -> None:
        self.faults = faults
        super().__init__("; ".join(f.reason for f in faults) or "drive fault")


class HeartbeatLost(DriveFault, BackendTimeout):
    """A drive node stopped sending heartbeats."""


class AxisErrorFault(DriveFault):
    """A drive node reported an axis error, or left closed-loop control."""


class BusFault(DriveFault, BackendError):
    """Sending on the CAN bus failed (``can.CanOperationError``)."""


def fault_error(faults: tuple[Fault, ...]) -> DriveFault:
    """The most specific error for a set of latched faults (by the oldest one)."""
    if not faults:
        return DriveFault(faults)
    kind = faults[0].kind
    if kind == FaultKind.HEARTBEAT_LOST:
        return HeartbeatLost(faults)
    if kind == FaultKind.BUS_ERROR:
        return BusFault(faults)
    return AxisErrorFault(faults)
