"""Graceful degradation (issue 34, item 3): late ticks shrink the soft search, never the fail-safe.

A fake clock that the planner moves on by a chosen time per tick drives the
level up and back down, so every assertion is about counts and order, never
about how fast this machine is. The real peek planner plans every tick, and a
spy on its fail-safe shows the admissibility test running on every candidate
at every level.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.runtime.loop import Runtime
from app.runtime.soft_search import (
    BRANCH_TURN_LEVELS,
    CANDIDATE_LEVEL,
    DOWN_AFTER_TICKS,
    FLOORS,
    MAX_LEVEL,
    SETTLE_TICKS,
    SoftSearch,
    SoftSearchPlanner,
    shrink,
)
from planner.config import PlannerParams
from planner.peek_pass import PeekPassPlanner
from planner.state import Observation, PlanResult
from tests.app.conftest import fast_settings
from tests.app.fakes import HallwayBackend
from tests.app.runtime.test_tick_budget import Clock, unstarted_client

PERIOD_S = 0.1
LATE_S = 0.09  # over UP_FRACTION (70 %) of the period, under the period: no deadline miss
FIT_S = 0.01


def test_late_ticks_step_the_level_up_settling_between_steps_and_fit_ticks_step_it_down() -> None:
    soft = SoftSearch(PERIOD_S)
    levels = []
    for seq in range(1, 12):
        soft.record(seq, LATE_S)
        levels.append(soft.level)
    # the first late tick steps up; then SETTLE_TICKS ticks pass before each next step, up to MAX_LEVEL
    assert SETTLE_TICKS == 3 and MAX_LEVEL == 3
    assert levels == [1, 1, 1, 2, 2, 2, 3, 3, 3, 3, 3]
    seq = 11
    down_at = []
    while soft.level > 0 and seq < 1000:
        seq += 1
        before = soft.level
        soft.record(seq, FIT_S)
        if soft.level != before:
            down_at.append((seq, soft.level))
    # one level at a time, each after DOWN_AFTER_TICKS fitting ticks (the smoothed time falls under
    # 40 % of the period within a few ticks, those count from then on)
    assert [level for _, level in down_at] == [2, 1, 0]
    gaps = np.diff([s for s, _ in down_at])
    assert list(gaps) == [DOWN_AFTER_TICKS, DOWN_AFTER_TICKS]
    assert [level for _, level in soft.changes] == [1, 2, 3, 2, 1, 0]


def test_a_deadline_miss_before_the_fit_run_is_long_enough_steps_up_and_restarts_the_count() -> None:
    soft = SoftSearch(PERIOD_S)
    soft.record(1, LATE_S)
    assert soft.level == 1
    seq = 1
    for _ in range(2 + DOWN_AFTER_TICKS - 1):  # two ticks until the smoothed time is under 40 %, then 39
        seq += 1
        soft.record(seq, FIT_S)
    assert soft.level == 1
    soft.record(seq + 1, 0.15)  # a miss: over the period
    assert soft.level == 2
    for i in range(DOWN_AFTER_TICKS):
        soft.record(seq + 2 + i, FIT_S)
        assert soft.level == (2 if i < DOWN_AFTER_TICKS - 1 else 1)


def test_switched_off_it_never_leaves_level_0() -> None:
    soft = SoftSearch(PERIOD_S, enabled=False)
    for seq in range(1, 20):
        soft.record(seq, 0.5)
    assert soft.level == 0 and soft.params_for(PlannerParams()) is None


def test_shrink_halves_the_samples_per_level_cuts_candidates_from_level_2_and_keeps_the_failsafe() -> None:
    base = PlannerParams(failsafe=1, failsafe_budget_ms=5.0)
    assert shrink(base, 0) is base
    got = [(p.psi_samples, p.prediction_samples, p.branch_turn_levels)
           for p in (shrink(base, level) for level in range(1, MAX_LEVEL + 1))]
    assert got == [(128, 10, 5), (64, 5, BRANCH_TURN_LEVELS), (32, FLOORS["prediction_samples"], BRANCH_TURN_LEVELS)]
    assert CANDIDATE_LEVEL == 2
    for level in range(1, MAX_LEVEL + 1):
        shrunk = shrink(base, level)
        same = {k for k in PlannerParams.model_fields if getattr(shrunk, k) == getattr(base, k)}
        assert set(PlannerParams.model_fields) - same <= {"psi_samples", "prediction_samples", "branch_turn_levels"}
        assert shrunk.failsafe == 1 and shrunk.failsafe_budget_ms == 5.0
    small = PlannerParams(psi_samples=20, prediction_samples=3, branch_turn_levels=1)
    deep = shrink(small, MAX_LEVEL)  # floors, and never above the value set
    assert (deep.psi_samples, deep.prediction_samples, deep.branch_turn_levels) == (16, 3, 1)


class SlowPeek(PeekPassPlanner):
    """The real peek planner; each tick moves the injected clock on by the next of ``durations_s``
    and notes the parameters it planned with and each fail-safe test (candidates, admissible)."""

    def __init__(self, clock: Clock, durations_s: list[float]) -> None:
        super().__init__()
        self.clock = clock
        self.durations_s = list(durations_s)
        self.used: list[PlannerParams] = []
        self.tests: list[tuple[int, int]] = []
        assess = self.failsafe.assess

        def spy(*args: Any, **kwargs: Any) -> Any:
            tick = assess(*args, **kwargs)
            self.tests.append((int(args[4].shape[0]), len(tick.admissible)))
            return tick

        self.failsafe.assess = spy  # type: ignore[method-assign]

    def plan_with(self, obs: Observation, params: PlannerParams) -> PlanResult:
        self.clock.now_s += self.durations_s.pop(0)
        self.used.append(params)
        return super().plan_with(obs, params)


def _degraded_runtime(tmp_path: Path, durations: list[float], degrade: bool = True) -> tuple[Runtime, SlowPeek]:
    clock = Clock()
    planner = SlowPeek(clock, durations)
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=1 / PERIOD_S, realtime=False, demo=False,
                                    store=False, degrade=degrade),
                      backend=HallwayBackend(), planner=planner, clock=clock)
    runtime.add_mission(15.0, 0.0, 0.5)
    return runtime, planner


def test_late_ticks_shrink_the_search_say_so_and_the_failsafe_test_runs_at_every_level(tmp_path: Path) -> None:
    durations = [LATE_S] * 8 + [FIT_S] * (3 * DOWN_AFTER_TICKS + 10)
    runtime, planner = _degraded_runtime(tmp_path, durations)
    assert isinstance(planner, SoftSearchPlanner)
    configured = planner.params
    client = unstarted_client(runtime)
    levels: list[int] = []
    states: list[Any] = []
    frames: list[Any] = []
    for _ in range(len(durations)):
        snap = runtime.tick()
        levels.append(0 if snap.degraded is None else snap.degraded.level)
        frames.append(json.loads(snap.frame)["degraded"])
        if len(states) < 10:
            states.append(client.get("/api/state").json()["degraded"])
    # a tick is planned at the level the ticks before it set: none shrunk the first one
    assert levels[:9] == [0, 1, 1, 1, 2, 2, 2, 3, 3]
    assert max(levels) == 3 and levels[-1] == 0
    steps = [b for a, b in zip(levels, levels[1:], strict=False) if a != b]
    assert steps == [1, 2, 3, 2, 1, 0]
    # the planner got the shrunk set for exactly the shrunk ticks, the operator's set otherwise
    for level, used in zip(levels, planner.used, strict=True):
        assert used == shrink(configured, level)
        assert (used is configured) == (level == 0)
    assert planner.params is configured and runtime.params()["psi_samples"] == 256  # never changed
    # the fail-safe's test ran once every tick, at every level, on every candidate scored
    assert len(planner.tests) == len(durations)
    by_level: dict[int, set[int]] = {}
    for level, (candidates, tested) in zip(levels, planner.tests, strict=True):
        assert tested == candidates
        by_level.setdefault(level, set()).add(candidates)
    assert max(by_level[CANDIDATE_LEVEL]) < min(by_level[0]), "level 2 scores a candidate subset"
    # the state and the stream frame say so
    assert states[0] is None and frames[0] is None
    assert states[1] == frames[1]
    assert states[1]["level"] == 1
    assert states[1]["shrunk"] == {"psi_samples": 128, "prediction_samples": 10}
    assert states[1]["configured"] == {"psi_samples": 256, "prediction_samples": 20}
    assert "fail-safe" in states[1]["reason"]
    assert frames[4]["level"] == CANDIDATE_LEVEL and frames[4]["shrunk"]["branch_turn_levels"] == BRANCH_TURN_LEVELS
    assert frames[-1] is None


def test_every_shrunk_tick_still_reports_the_admissibility_test(tmp_path: Path) -> None:
    durations = [LATE_S] * 10
    runtime, _ = _degraded_runtime(tmp_path, durations)
    for _ in durations:
        snap = runtime.tick()
        assert "failsafe_admissible" in snap.plan.extras


@pytest.mark.parametrize("degrade", [False])
def test_switched_off_the_loop_plans_as_set_however_late(tmp_path: Path, degrade: bool) -> None:
    durations = [LATE_S] * 10
    runtime, planner = _degraded_runtime(tmp_path, durations, degrade=degrade)
    snaps = [runtime.tick() for _ in durations]
    assert all(s.degraded is None for s in snaps)
    assert all(used is planner.params for used in planner.used)
