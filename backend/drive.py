"""Drive health as operators see it: ``DriveState`` and ``DriveStatus``."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class DriveState(StrEnum):
    """What the drive is doing; the value is the text the dashboard shows."""

    READY = "ready"
    """Enabled: commands move the robot."""
    IDLE = "idle"
    """Healthy but not enabled (starting, or not yet in closed loop)."""
    FAULT = "fault"
    """A latched fault stops the drive until ``reset_faults()``."""
    CLOSED = "closed"
    """The backend was closed; it cannot be reopened."""


@dataclass(frozen=True)
class DriveStatus:
    """Drive health as shown to operators.

    Attributes:
        state: what the drive is doing (a ``DriveState``; its text value is
            accepted and converted on construction).
        faults: human-readable reasons of active (latched) faults.
        details: backend-specific numbers (e.g. per-axis heartbeat age [s]).

    Raises:
        ValueError: ``state`` names no ``DriveState``.
    """

    state: DriveState = DriveState.READY
    faults: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "state", DriveState(self.state))

    @property
    def faulted(self) -> bool:
        return bool(self.faults)
