"""Per-stage CPU time of one planning tick, for the benchmark's profile.

The tick of Sharma & How's planner ("Look Before You Leap", §IV) runs in
stages (rollouts, map, visibility, prediction, Psi, one critic per term,
selection); ``StageClock`` records the thread CPU time each one takes, so
``peekpass bench planner`` can report where a tick's time goes. CPU time of
the calling thread, not wall time: other processes on a shared machine do not
count against a stage.
"""

from __future__ import annotations

import time


class StageClock:
    """Laps of the thread's CPU clock, summed per stage name [ms].

    Attributes:
        ms: stage name -> CPU milliseconds, in the order the stages first ran.
    """

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._last_ns = time.thread_time_ns()

    def lap(self, stage: str) -> None:
        """Charge the CPU time since the previous lap (or the start) to ``stage``."""
        self.lap_ms(stage)

    def lap_ms(self, stage: str) -> float:
        """``lap(stage)``, returning the milliseconds charged by this lap."""
        now = time.thread_time_ns()
        ms = (now - self._last_ns) / 1.0e6
        self.ms[stage] = self.ms.get(stage, 0.0) + ms
        self._last_ns = now
        return ms
