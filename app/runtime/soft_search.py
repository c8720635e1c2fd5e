"""Graceful degradation: a smaller soft search while the control loop's ticks run late.

On a machine whose cores are busy with other work, the peek-and-pass planner
(Sharma & How, "Look Before You Leap") spends most of a late tick waiting for
a core, not computing (docs/BENCHMARKS.md, "Busy machine"). ``SoftSearch``
watches each tick's busy time (observe to act) and, while a smoothed value
runs over a share of the period, plans the next ticks with a smaller soft
search: fewer hypothetical humans (``psi_samples``) and fewer predicted
samples per tracked human (``prediction_samples``), halved per level, and from
level 2 a candidate subset (at most 3 turn-rate targets per later primitive,
``branch_turn_levels``). It steps back up, one level at a time, once ticks
fit again for a while (hysteresis). The horizon, the first primitive's
targets and the fail-safe stay as the operator set them: the fail-safe's
admissibility test runs on every candidate scored at every level
(``planner.failsafe``; when it cannot finish in time, the stored contingency
runs, ``failsafe_budget_ms``).

The operator's parameters are never changed: the shrunk set is derived per
tick and handed to the planner for that tick only (``plan_with``); the state
says so (``Degraded``: ``/api/state`` and the stream frame's ``degraded``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from planner.config import PlannerParams
from planner.state import Observation, PlanResult
from recording.snapshot import Degraded

#: the deepest level: each level halves the shrunk fields once more (level 3: an eighth)
MAX_LEVEL = 3
#: a smoothed tick over this share of the period steps the level up
UP_FRACTION = 0.7
#: a smoothed tick under this share of the period counts towards stepping down
DOWN_FRACTION = 0.4
#: weight of the newest tick in the smoothed tick time
SMOOTHING = 0.3
#: ticks after a step up before the next one (the smaller search needs a tick or two to show)
SETTLE_TICKS = 3
#: consecutive ticks under ``DOWN_FRACTION`` before a step down
DOWN_AFTER_TICKS = 40
#: the sample counts halved per level and the least each may go down to
FLOORS: dict[str, int] = {"psi_samples": 16, "prediction_samples": 4}
#: from this level on, a candidate subset: each later primitive keeps at most
#: ``BRANCH_TURN_LEVELS`` turn-rate targets (odd: straight ahead stays)
CANDIDATE_LEVEL = 2
BRANCH_TURN_LEVELS = 3
#: every field a level may shrink
SHRUNK_FIELDS = (*FLOORS, "branch_turn_levels")


@runtime_checkable
class SoftSearchPlanner(Protocol):
    """A planner that can plan one tick with a parameter set other than its own (``PlannerParams``)."""

    @property
    def params(self) -> PlannerParams: ...

    def plan_with(self, obs: Observation, params: PlannerParams) -> PlanResult:
        """One tick with ``params`` instead of ``self.params`` (which stay as they are)."""
        ...


def shrink(params: PlannerParams, level: int) -> PlannerParams:
    """``params`` with each of ``FLOORS``'s fields divided by ``2 ** level`` (not below its floor,
    never above its own value) and, from ``CANDIDATE_LEVEL`` on, at most ``BRANCH_TURN_LEVELS``
    turn-rate targets per later primitive; every other field, the fail-safe's included, as it is."""
    if level <= 0:
        return params
    update: dict[str, int] = {}
    for name, floor in FLOORS.items():
        value = int(getattr(params, name))
        update[name] = min(value, max(floor, value >> level))
    if level >= CANDIDATE_LEVEL:
        update["branch_turn_levels"] = min(params.branch_turn_levels, BRANCH_TURN_LEVELS)
    return params.model_copy(update=update)


class SoftSearch:
    """The degradation level of the soft search, from each tick's busy time.

    Args:
        period_s: control tick period [s].
        enabled: False keeps level 0 whatever the ticks take (``PEEKPASS_DEGRADE=false``).
    """

    def __init__(self, period_s: float, enabled: bool = True) -> None:
        self.period_s = period_s
        self.enabled = enabled
        self.level = 0
        self.smoothed_s = 0.0
        #: level changes since start, ``(tick seq, new level)``, oldest first (the last 50)
        self.changes: list[tuple[int, int]] = []
        self._since_up = SETTLE_TICKS
        self._fit = 0
        self._cache: tuple[PlannerParams, int, PlannerParams] | None = None

    def record(self, seq: int, busy_s: float) -> None:
        """Note tick ``seq``'s busy time (observe to act) [s]; may step the level up or down."""
        self.smoothed_s = busy_s if not self.smoothed_s else (
            SMOOTHING * busy_s + (1.0 - SMOOTHING) * self.smoothed_s)
        if not self.enabled:
            return
        self._since_up += 1
        late = self.smoothed_s > UP_FRACTION * self.period_s or busy_s > self.period_s
        if late:
            self._fit = 0
            if self.level < MAX_LEVEL and self._since_up >= SETTLE_TICKS:
                self._step(seq, self.level + 1)
                self._since_up = 0
            return
        self._fit = self._fit + 1 if self.smoothed_s < DOWN_FRACTION * self.period_s else 0
        if self.level > 0 and self._fit >= DOWN_AFTER_TICKS:
            self._step(seq, self.level - 1)
            self._fit = 0

    def _step(self, seq: int, level: int) -> None:
        self.level = level
        self.changes = [*self.changes[-49:], (seq, level)]

    def params_for(self, params: PlannerParams) -> PlannerParams | None:
        """The shrunk set to plan the next tick with; None at level 0 (plan with ``params``).
        The same object while ``params`` and the level stay (so a planner process is sent it once)."""
        if self.level == 0:
            return None
        cached = self._cache
        if cached is not None and cached[0] is params and cached[1] == self.level:
            return cached[2]
        shrunk = shrink(params, self.level)
        self._cache = (params, self.level, shrunk)
        return shrunk

    def state(self, params: PlannerParams, used: PlannerParams) -> Degraded | None:
        """What the state says of a tick planned with ``used`` instead of ``params`` (None: not shrunk)."""
        if used is params:
            return None
        changed = [name for name in SHRUNK_FIELDS if getattr(used, name) != getattr(params, name)]
        shrunk = {name: int(getattr(used, name)) for name in changed}
        configured = {name: int(getattr(params, name)) for name in changed}
        smoothed_ms = self.smoothed_s * 1e3
        what = ", ".join(f"{name} {configured[name]} -> {shrunk[name]}" for name in changed) or "nothing left to shrink"
        reason = (f"ticks late (smoothed {smoothed_ms:.0f} ms of a {self.period_s * 1e3:.0f} ms period): "
                  f"soft search shrunk, {what}; the fail-safe's test still runs on every candidate")
        return Degraded(self.level, shrunk, configured, round(smoothed_ms, 2), reason)
