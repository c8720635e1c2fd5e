"""Mission queue: goals run one at a time, in the order they were posted.

Part of the dashboard app for the peek-and-pass planner of Sharma & How ("Look
Before You Leap", MIT). A mission is a goal position in the hallway frame ``W``
and a tolerance; its status moves queued -> active -> succeeded | failed |
cancelled. The queue is plain data guarded by the runtime's lock; it never
talks to a backend itself.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import replace

from recording.mission import Mission, MissionStatus


class QueueFull(Exception):
    """The queue already holds ``max_pending`` unfinished missions."""


class MissionQueue:
    """Ordered missions; at most one active. Not thread-safe: callers hold the runtime lock.

    Args:
        keep_finished: finished missions kept for display; older ones are dropped.
        max_pending: most unfinished (queued or active) missions at once.
    """

    def __init__(self, keep_finished: int = 100, max_pending: int = 100) -> None:
        if max_pending < 1:
            raise ValueError(f"max_pending must be >= 1, got {max_pending}")
        self._missions: dict[str, Mission] = {}
        self._ids = itertools.count(1)
        self._keep_finished = keep_finished
        self.max_pending = max_pending

    def pending_count(self) -> int:
        """Queued and active missions."""
        return sum(1 for m in self._missions.values() if not m.status.finished)

    def add(self, goal_x_m: float, goal_y_m: float, tolerance_m: float, demo: bool = False) -> Mission:
        """Queue a goal.

        Raises:
            QueueFull: ``max_pending`` missions are already queued or active.
        """
        if self.pending_count() >= self.max_pending:
            raise QueueFull(
                f"the mission queue is full ({self.max_pending} queued or active); "
                "wait for some to finish or cancel some"
            )
        mission = Mission(
            mission_id=f"m{next(self._ids)}",
            goal_x_m=goal_x_m,
            goal_y_m=goal_y_m,
            tolerance_m=tolerance_m,
            demo=demo,
            created_s=time.time(),
        )
        self._missions[mission.mission_id] = mission
        self._prune()
        return mission

    def get(self, mission_id: str) -> Mission | None:
        return self._missions.get(mission_id)

    def all(self) -> list[Mission]:
        return list(self._missions.values())

    @property
    def active(self) -> Mission | None:
        for mission in self._missions.values():
            if mission.status is MissionStatus.ACTIVE:
                return mission
        return None

    def pending(self) -> bool:
        """Whether any mission is queued or active."""
        return any(not m.status.finished for m in self._missions.values())

    def activate_next(self) -> Mission | None:
        """Make the oldest queued mission active when none is; return the active one."""
        current = self.active
        if current is not None:
            return current
        for mission in self._missions.values():
            if mission.status is MissionStatus.QUEUED:
                started = replace(mission, status=MissionStatus.ACTIVE, started_s=time.time())
                self._missions[mission.mission_id] = started
                return started
        return None

    def finish(self, mission_id: str, status: MissionStatus, reason: str = "") -> Mission | None:
        """Move a mission to a final status (no-op when already finished)."""
        mission = self._missions.get(mission_id)
        if mission is None or mission.status.finished:
            return mission
        done = replace(mission, status=status, finished_s=time.time(), reason=reason)
        self._missions[mission_id] = done
        return done

    def cancel(self, mission_id: str) -> Mission | None:
        return self.finish(mission_id, MissionStatus.CANCELLED, "cancelled by operator")

    def cancel_demo(self) -> None:
        """Cancel unfinished demo missions (an operator goal takes over)."""
        for mission in list(self._missions.values()):
            if mission.demo and not mission.status.finished:
                self.finish(mission.mission_id, MissionStatus.CANCELLED, "operator mission")

    def _prune(self) -> None:
        finished = [m for m in self._missions.values() if m.status.finished]
        for mission in finished[: max(0, len(finished) - self._keep_finished)]:
            del self._missions[mission.mission_id]
