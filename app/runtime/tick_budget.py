"""Refuse planner parameters whose tick would not fit the control period; track deadline misses.

The peek-and-pass planner (Sharma & How, "Look Before You Leap") has
parameters that are each in range but together make one tick take seconds
(``psi_samples=8192`` with the largest primitive tree). ``TickBudget`` turns
the planner's operation count (``planner.tick_cost``) into seconds with a
per-machine constant measured once at start-up (``calibrate_s_per_op``: a
few timed ticks of the real planner on a synthetic hallway), and refuses a
change whose estimate exceeds half the tick period, naming the fields.

``DeadlineMonitor`` counts the ticks whose planning overran the period: every
miss is a warning; several in a row, or one over twice the period, a fault.
"""

from __future__ import annotations

import functools
import time
from collections import deque
from dataclasses import dataclass

from planner.config import PlannerParams
from planner.peek_pass import PeekPassPlanner
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation
from planner.tick_cost import COST_FIELDS, operation_count

#: share of the tick period the planner may use by estimate
BUDGET_FRACTION = 0.5
#: consecutive deadline misses that make a fault
MISSES_FOR_FAULT = 3
#: a single tick over this many periods is a fault at once
FAULT_PERIODS = 2.0
#: deadline-miss warnings kept for /api/state
WARNINGS_KEPT = 20


class TooCostly(Exception):
    """A parameter set whose estimated tick cost exceeds the budget.

    Attributes:
        fields: the changed parameters that drive the cost.
        estimate_s: estimated planning time per tick [s].
        budget_s: what the tick period allows [s].
    """

    def __init__(self, fields: tuple[str, ...], estimate_s: float, budget_s: float) -> None:
        self.fields = fields
        self.estimate_s = estimate_s
        self.budget_s = budget_s
        super().__init__(
            f"estimated planning time {estimate_s * 1e3:.0f} ms per tick exceeds the budget of "
            f"{budget_s * 1e3:.0f} ms (half the tick period); lower {', '.join(fields)}"
        )


@functools.cache
def calibrate_s_per_op(repeats: int = 3) -> float:
    """Seconds per planner operation on this machine: the fastest of ``repeats`` timed ticks
    of the real planner (after a warm-up tick) over their operation count. Cached per process.
    """

    walkers = (Walker(8.0, 0.3, 1.0), Walker(12.0, -0.8, -1.0), Walker(15.0, 0.5, 0.5),
               Walker(9.5, -0.9, 0.8))
    obs = hallway_observation(RobotState(5.0, 0.0, 0.0, 1.0, 0.0), walkers, 45.0,
                              track_hidden=True)
    params = PlannerParams(psi_samples=1024)
    planner = PeekPassPlanner(params)
    planner.plan(obs)
    best = float("inf")
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        planner.plan(obs)
        best = min(best, time.perf_counter() - start)
    return best / operation_count(params, humans=len(obs.tracks))


@dataclass(frozen=True)
class TickBudget:
    """Estimated planning time against the tick period.

    Attributes:
        s_per_op: seconds per operation (``calibrate_s_per_op``) [s].
        period_s: control tick period [s].
    """

    s_per_op: float
    period_s: float

    @property
    def budget_s(self) -> float:
        return BUDGET_FRACTION * self.period_s

    def estimate_s(self, params: PlannerParams) -> float:
        """Estimated planning time of one tick [s]."""
        return operation_count(params) * self.s_per_op

    def check(self, current: PlannerParams, new: PlannerParams, changed: tuple[str, ...]) -> None:
        """Refuse ``new`` when it is over budget and costlier than ``current``.

        A change that lowers the cost is always taken, so an operator can step
        down from a set that a slower machine finds too costly.

        Raises:
            TooCostly: naming the changed cost-driving fields.
        """
        estimate = self.estimate_s(new)
        if estimate <= self.budget_s or operation_count(new) <= operation_count(current):
            return
        fields = tuple(name for name in changed if name in COST_FIELDS) or COST_FIELDS
        raise TooCostly(fields, estimate, self.budget_s)


class DeadlineMonitor:
    """Counts planning deadline misses; warns on each, faults on a run or a gross overrun.

    Args:
        period_s: control tick period, the planner's deadline [s].
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.misses = 0
        self.in_a_row = 0
        self.warnings: deque[str] = deque(maxlen=WARNINGS_KEPT)
        self.fault = ""

    def record(self, seq: int, plan_s: float, warm_up: bool = False) -> None:
        """Note tick ``seq``'s planning time [s]; updates ``warnings`` and ``fault``.

        ``warm_up`` marks the first tick after a start, a planner switch or a
        parameter change (caches rebuilt): a miss there is a warning only.
        """
        if warm_up and plan_s > self.period_s:
            self.misses += 1
            self.warnings.append(
                f"tick {seq}: planner deadline missed, {plan_s * 1e3:.0f} ms > "
                f"{self.period_s * 1e3:.0f} ms period (warm-up tick)"
            )
            return
        if plan_s <= self.period_s:
            self.in_a_row = 0
            self.fault = ""
            return
        self.misses += 1
        self.in_a_row += 1
        self.warnings.append(
            f"tick {seq}: planner deadline missed, {plan_s * 1e3:.0f} ms > "
            f"{self.period_s * 1e3:.0f} ms period ({self.in_a_row} in a row)"
        )
        if self.in_a_row >= MISSES_FOR_FAULT:
            self.fault = f"planner missed {self.in_a_row} deadlines in a row"
        elif plan_s > FAULT_PERIODS * self.period_s:
            self.fault = (f"planner tick took {plan_s * 1e3:.0f} ms, over "
                          f"{FAULT_PERIODS:g} periods ({FAULT_PERIODS * self.period_s * 1e3:.0f} ms)")
