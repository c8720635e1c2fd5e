"""The mission a snapshot names: a goal and its status (the runtime's queue runs them).

A mission is a goal position in the hallway frame ``W`` and a tolerance; its
status moves queued -> active -> succeeded | failed | cancelled. The types
live here, beside the ``Snapshot`` that carries the active one, so that a
recording and the dashboard frame can name it; the queue that orders them is
``app.runtime.missions``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class MissionStatus(StrEnum):
    QUEUED = "queued"
    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def finished(self) -> bool:
        return self in (MissionStatus.SUCCEEDED, MissionStatus.FAILED, MissionStatus.CANCELLED)


@dataclass(frozen=True)
class Mission:
    """One goal.

    Attributes:
        mission_id: unique id (``m1``, ``m2``, ...).
        goal_x_m, goal_y_m: goal position in ``W`` [m].
        tolerance_m: success radius [m].
        status: current status.
        demo: True for the automatic demo mission.
        created_s, started_s, finished_s: wall-clock epoch times [s] (None: not yet).
        reason: why it failed or was cancelled.
    """

    mission_id: str
    goal_x_m: float
    goal_y_m: float
    tolerance_m: float
    status: MissionStatus = MissionStatus.QUEUED
    demo: bool = False
    created_s: float = 0.0
    started_s: float | None = None
    finished_s: float | None = None
    reason: str = ""
