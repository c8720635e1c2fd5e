"""The neutral robot-backend contract that ``sim`` and ``drivers`` both implement.

It imports only ``planner.state`` types, so the simulator and the CAN driver
depend on it without depending on each other; ``app`` wires them together.

- ``base``: ``RobotBackend``, the abstract backend (lifecycle, per-tick calls,
  episode and ground-truth members with hardware defaults), and
  ``SimulatedWorld``, the simulated surroundings hardware overlays;
- ``drive``: ``DriveState``, ``DriveStatus``; ``truth``: ``GroundTruth``;
- ``errors``: the ``BackendError`` hierarchy;
- ``registry``: ``BACKENDS`` by name, imported on demand.
"""

from __future__ import annotations

from backend.base import RobotBackend, SimulatedWorld
from backend.drive import DriveState, DriveStatus
from backend.errors import (
    BackendError,
    BackendInitError,
    BackendNotSupported,
    BackendTimeout,
    MotorFault,
    UnknownBackendError,
)
from backend.registry import BACKENDS, backend_class
from backend.truth import GroundTruth

__all__ = [
    "BACKENDS",
    "BackendError",
    "BackendInitError",
    "BackendNotSupported",
    "BackendTimeout",
    "DriveState",
    "DriveStatus",
    "GroundTruth",
    "MotorFault",
    "RobotBackend",
    "SimulatedWorld",
    "UnknownBackendError",
    "backend_class",
]
