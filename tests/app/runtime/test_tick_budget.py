"""Planner parameters that would stall the loop are refused; every deadline miss is reported.

The operation count is checked against the primitive tree the planner really
builds; the budget uses an injected seconds-per-operation constant, and the
deadline monitor an injected clock with a fake slow planner, so every
assertion is about counts and order, never about how fast this machine is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.runtime.tick_budget import MISSES_FOR_FAULT, DeadlineMonitor, TickBudget, TooCostly
from app.settings import Settings
from app.web.main import create_app
from planner.config import PlannerParams
from planner.peek_pass import PeekPassPlanner
from planner.primitives import Limits, build_library
from planner.state import Observation, PlanResult
from planner.tick_cost import candidate_count, operation_count
from safety import Source
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend

#: the combination of issue 13 that took the loop down to 0.2 Hz
STALL = {"psi_samples": 8192, "prediction_samples": 256, "first_turn_levels": 31,
         "branch_speed_levels": 9, "branch_turn_levels": 15}
#: a machine on which the defaults take about 10 ms per tick [s per operation]
S_PER_OP = 10e-3 / operation_count(PlannerParams())


@pytest.mark.parametrize("changes", [{}, {"first_turn_levels": 3}, {"branch_speed_levels": 1},
                                     {"horizon_s": 1.0, "primitive_duration_s": 1.0}, STALL])
def test_candidate_count_is_the_size_of_the_tree_the_planner_builds(changes: dict[str, Any]) -> None:
    params = PlannerParams(**changes)
    assert candidate_count(params) == build_library(params, Limits.from_params(params, 3.0)).size


def test_the_count_grows_with_every_cost_parameter() -> None:
    base = operation_count(PlannerParams())
    for name, value in [("psi_samples", 512), ("prediction_samples", 40), ("first_turn_levels", 9),
                        ("horizon_s", 4.0), ("costmap_resolution_m", 0.025)]:
        assert operation_count(PlannerParams(**{name: value})) > base, name
    assert operation_count(PlannerParams(**STALL)) > 500 * base


def test_the_budget_refuses_a_costly_set_naming_the_fields_and_always_lets_cost_go_down() -> None:
    budget = TickBudget(S_PER_OP, period_s=0.1)
    defaults = PlannerParams()
    budget.check(defaults, defaults.with_changes({"alpha_peek": 0.5}), ("alpha_peek",))
    stall = defaults.with_changes(STALL)
    with pytest.raises(TooCostly) as info:
        budget.check(defaults, stall, (*STALL, "alpha_peek"))
    assert info.value.fields == tuple(STALL)  # the cost fields that changed, in order
    assert info.value.estimate_s > budget.budget_s == pytest.approx(0.05)
    lower = stall.with_changes({"psi_samples": 4096})
    budget.check(stall, lower, ("psi_samples",))  # over budget still, but cheaper: taken


def unstarted_client(runtime: Runtime) -> TestClient:
    """The routes over ``runtime`` without the app's lifespan: no loop thread, ticks by hand."""
    app = create_app(runtime.settings, runtime=runtime)
    app.state.runtime = runtime
    return TestClient(app)


def runtime_with_peek(tmp_path: Path, **kwargs: Any) -> Runtime:
    return Runtime(fast_settings(data_dir=tmp_path, tick_hz=10.0, demo=False, store=False),
                   backend=HallwayBackend(), planner=PeekPassPlanner(), **kwargs)


def test_patch_params_refuses_the_stalling_set_with_a_422_naming_the_fields(tmp_path: Path) -> None:
    runtime = runtime_with_peek(tmp_path, s_per_op=S_PER_OP)
    client = unstarted_client(runtime)
    before = client.get("/api/params").json()
    response = client.patch("/api/params", json=STALL)
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    assert [item["loc"] for item in detail] == [["body", name] for name in STALL]
    assert all(item["type"] == "tick_budget" and "half the tick period" in item["msg"]
               for item in detail)
    assert client.get("/api/params").json() == before  # nothing applied
    one = client.patch("/api/params", json={"psi_samples": 512})  # in budget: accepted
    assert one.status_code == 200 and one.json()["params"]["psi_samples"] == 512


def test_start_calibrates_the_budget_for_planners_with_planner_params(tmp_path: Path) -> None:
    runtime = runtime_with_peek(tmp_path)
    assert runtime.tick_budget is None
    with TestClient(create_app(runtime.settings, runtime=runtime)):
        assert runtime.tick_budget is not None and runtime.tick_budget.s_per_op > 0.0
        assert runtime.tick_budget.estimate_s(PlannerParams(**STALL)) > runtime.tick_budget.budget_s


class Clock:
    def __init__(self) -> None:
        self.now_s = 50.0

    def __call__(self) -> float:
        return self.now_s


class SlowPlanner(GoalPlanner):
    """Each plan moves the injected clock on by the next of ``durations_s``."""

    def __init__(self, clock: Clock, durations_s: list[float]) -> None:
        super().__init__(speed_mps=0.5)
        self.clock = clock
        self.durations_s = list(durations_s)

    def plan(self, obs: Observation) -> PlanResult:
        self.clock.now_s += self.durations_s.pop(0)
        return super().plan(obs)


def test_every_deadline_miss_is_a_warning_and_a_run_of_them_a_fault(tmp_path: Path) -> None:
    period = 0.1
    durations = [0.05, 0.15, 0.05, 0.12, 0.12, 0.12, 0.05, 0.25, 0.05, 0.25]
    clock = Clock()
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=1 / period, realtime=False,
                                    demo=False, store=False),
                      backend=HallwayBackend(), planner=SlowPlanner(clock, durations), clock=clock)
    runtime.add_mission(15.0, 0.0, 0.5)
    client = unstarted_client(runtime)
    seen: list[tuple[int, int, bool]] = []  # (misses, warnings, deadline fault) per tick
    for i in range(len(durations)):
        if i == len(durations) - 1:
            runtime.update_params({"c1": 2.0})  # the next tick is a warm-up tick
        runtime.tick()
        state = client.get("/api/state").json()
        fault = any("deadline" in f or "over 2 periods" in f for f in state["faults"])
        seen.append((state["deadline_misses"], len(state["warnings"]), fault))
    assert seen == [
        (0, 0, False),  # on time
        (1, 1, False),  # one miss: a warning only
        (1, 1, False),
        (2, 2, False),
        (3, 3, False),
        (4, 4, True),   # MISSES_FOR_FAULT in a row
        (4, 4, False),  # on time again: the fault clears (the planner stays on hold)
        (5, 5, True),   # one tick over twice the period
        (5, 5, False),
        (6, 6, False),  # the same overrun right after a parameter change: a warning only
    ]
    assert MISSES_FOR_FAULT == 3
    warnings = client.get("/api/state").json()["warnings"]
    assert warnings[0].startswith("tick 2: planner deadline missed, 150 ms > 100 ms period")
    assert "(3 in a row)" in warnings[3] and "(warm-up tick)" in warnings[-1]
    assert runtime.governor.on_hold, "a deadline fault stops the robot until resume"


def test_a_deadline_fault_stops_the_robot(tmp_path: Path) -> None:
    monitor = DeadlineMonitor(period_s=0.1)
    for seq in range(1, 4):
        monitor.record(seq, 0.11)
    assert monitor.fault and monitor.misses == 3
    clock = Clock()
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=10.0, realtime=False, demo=False,
                                    store=False),
                      backend=HallwayBackend(), planner=SlowPlanner(clock, [0.05, 0.3]),
                      clock=clock)
    runtime.add_mission(15.0, 0.0, 0.5)
    first, second = runtime.tick(), runtime.tick()  # the first is a warm-up tick
    assert first.decision is not None and first.decision.source is Source.PLANNER
    assert second.decision is not None and second.decision.source is Source.FAULT
    assert second.decision.command.v_mps == 0.0


def test_a_20_hz_loop_gives_the_planner_half_of_its_50_ms_period(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PEEKPASS_TICK_HZ", raising=False)
    runtime = Runtime(fast_settings(data_dir=tmp_path, tick_hz=20.0, demo=False, store=False),
                      backend=HallwayBackend(), planner=PeekPassPlanner(), s_per_op=S_PER_OP)
    assert runtime.tick_budget is not None
    assert runtime.tick_budget.period_s == pytest.approx(0.05)
    assert runtime.tick_budget.budget_s == pytest.approx(0.025)
    assert runtime.deadlines.period_s == pytest.approx(0.05)  # a miss is a tick over 50 ms
    defaults = PlannerParams()
    # on the machine where the defaults take 10 ms, psi_samples=1024 takes about 32 ms: over
    # half the 50 ms period, so refused at 20 Hz, while the 10 Hz budget (50 ms) takes it
    costly = defaults.with_changes({"psi_samples": 1024})
    runtime.tick_budget.check(defaults, defaults, ())
    with pytest.raises(TooCostly):
        runtime.tick_budget.check(defaults, costly, ("psi_samples",))
    slow = Runtime(fast_settings(data_dir=tmp_path, tick_hz=Settings().tick_hz, demo=False, store=False),
                   backend=HallwayBackend(), planner=PeekPassPlanner(), s_per_op=S_PER_OP)
    assert slow.tick_budget is not None and slow.tick_budget.period_s == pytest.approx(0.1)
    slow.tick_budget.check(defaults, costly, ("psi_samples",))


#: issue 29's set: fine cells, the widest band, the longest footprints, a reveal check every
#: step; each in range, together the loop ran at 2.6 Hz (on this machine's planner about 70x
#: the defaults' tick time)
FINE_MAP: dict[str, Any] = {"costmap_resolution_m": 0.006, "inflation_m": 3.0, "footprint_lidar_range_m": 50.0,
            "footprint_camera_range_m": 50.0, "reveal_check_steps": 1}


def test_the_map_and_reveal_fields_are_counted() -> None:
    base = operation_count(PlannerParams())
    assert operation_count(PlannerParams(reveal_check_steps=1)) > base
    assert operation_count(PlannerParams(inflation_m=3.0)) > base
    # a 0.006 m map is ~1300x the cells of the 0.05 m default: it must weigh like it
    assert operation_count(PlannerParams(**FINE_MAP)) > 20 * base


def test_patch_params_refuses_the_fine_map_set_naming_its_cost_fields(tmp_path: Path) -> None:
    runtime = runtime_with_peek(tmp_path, s_per_op=S_PER_OP)
    client = unstarted_client(runtime)
    before = client.get("/api/params").json()
    response = client.patch("/api/params", json=FINE_MAP)
    assert response.status_code == 422, response.text
    assert [item["loc"] for item in response.json()["detail"]] == [
        ["body", "costmap_resolution_m"], ["body", "inflation_m"], ["body", "reveal_check_steps"]]
    assert client.get("/api/params").json() == before  # nothing applied
    assert client.patch("/api/params", json={"reveal_check_steps": 2}).status_code == 200
