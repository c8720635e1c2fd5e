"""Oblivious and held walkers, the forced-emergence scenes, and the stuck outcome."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.state import Command, RobotState
from sim.backend import STUCK_PROGRESS_M, STUCK_WINDOW_S, SimBackend
from sim.emergence import DEFAULT_HOLD_M, EMERGE_SPEED_MPS, EMERGENCE_SCENES
from sim.scenarios import SCENARIOS, HumanSpec, ScenarioError, make_scenario
from tests.scenes import placed_scenario

ROBOT_AT = RobotState(10.0, -0.75, 0.0)


def _held_still(sim: SimBackend, state: RobotState, seconds: float) -> list[tuple[np.ndarray, np.ndarray, set[int]]]:
    """Hold the robot at ``state`` for ``seconds`` in 0.1 s ticks; per tick (positions, velocities, seen ids)."""
    log = []
    for _ in range(int(round(seconds / 0.1))):
        sim.set_robot_state(state)
        seen = {t.track_id for t in sim.observe().tracks}
        sim.send(Command.stop())
        sim.advance(0.1)
        log.append((sim.crowd.positions_W.copy(), sim.crowd.velocities_W.copy(), seen))
    return log


def _passing(oblivious: bool) -> HumanSpec:
    """A walker coming down the hallway at 1.3 m/s whose line passes 0.65 m from the robot's centre."""
    return HumanSpec(16.0, -0.1, -1, 1.3, -0.1, route=((16.0, -0.1), (-1.0, -0.1)), oblivious=oblivious)


def test_an_oblivious_walker_ignores_the_robot_and_keeps_its_speed() -> None:
    sim = SimBackend(placed_scenario((_passing(True),)), stuck_window_s=None)
    log = _held_still(sim, ROBOT_AT, 8.0)
    walking = [(p[0], v[0]) for p, v, _ in log if p[0, 0] > 0.0]
    assert len(walking) > 50
    for k, (p, v) in enumerate(walking):
        assert v == pytest.approx([-1.3, 0.0], abs=1e-12)
        assert p == pytest.approx([16.0 - 1.3 * 0.1 * (k + 1), -0.1], abs=1e-9)
    assert np.all(sim.crowd.robot_deviation_W == 0.0)
    # The same walker, not oblivious, steps aside for the robot it passes 0.1 m from.
    control = SimBackend(placed_scenario((_passing(False),)), stuck_window_s=None)
    lateral = [abs(p[0, 1] + 0.1) for p, _, _ in _held_still(control, ROBOT_AT, 8.0) if p[0, 0] > 0.0]
    assert max(lateral) > 0.05


def _held(hold_m: float, hold_from: tuple[float, float] | None = None) -> HumanSpec:
    return HumanSpec(15.0, 0.75, -1, 1.2, 0.75, route=((15.0, 0.75), (-1.0, 0.75)), oblivious=True,
                     hold_until_within_m=hold_m, hold_from_xy=hold_from)


def test_a_held_walker_stands_at_its_first_point_until_the_robot_comes_within_the_distance() -> None:
    sim = SimBackend(placed_scenario((_held(4.0),)), stuck_window_s=None)
    # 4.09 m from the walker: still held.
    for pos, vel, _ in _held_still(sim, RobotState(11.2, -0.75, 0.0), 3.0):
        assert pos[0] == pytest.approx([15.0, 0.75], abs=1e-12) and np.all(vel[0] == 0.0)
    assert bool(sim.crowd.holding[0]) and math.isnan(sim.crowd.released_s[0])
    # 3.81 m: released at once, then walks its route at its speed.
    log = _held_still(sim, RobotState(11.5, -0.75, 0.0), 1.0)
    assert not sim.crowd.holding[0] and sim.crowd.released_s[0] == pytest.approx(3.0)
    assert log[-1][1][0] == pytest.approx([-1.2, 0.0], abs=1e-12)
    assert log[-1][0][0] == pytest.approx([15.0 - 1.2, 0.75], abs=1e-9)
    assert sim.metrics()["released_walkers"] == 1


def test_a_hold_is_measured_from_its_stated_point() -> None:
    sim = SimBackend(placed_scenario((_held(1.0, hold_from=(11.0, -0.75)),)), stuck_window_s=None)
    _held_still(sim, RobotState(9.8, -0.75, 0.0), 1.0)
    assert sim.crowd.holding[0]
    _held_still(sim, RobotState(10.2, -0.75, 0.0), 0.2)
    assert not sim.crowd.holding[0]


@pytest.mark.parametrize("name, hold_m", [("emerge-door", 1.5), ("emerge-cross", 1.5), ("emerge-bend", 4.0)])
def test_the_emerging_walker_waits_unseen_behind_its_hazard_then_steps_out(name: str, hold_m: float) -> None:
    """A robot driving its route at 3 m/s never sees the walker before releasing it at the hold distance."""
    sc = make_scenario(name, seed=1000, hold_m=hold_m)
    walker = sc.placed[0]
    assert walker.oblivious and walker.hold_until_within_m == hold_m and walker.speed_mps == EMERGE_SPEED_MPS
    sim = SimBackend(sc, stop_on_collision=False, stuck_window_s=None)
    route = sim.route
    along = route.locate(np.array(sc.robot_start[:2])).along_m
    anchor = np.array(walker.hold_from_xy)
    released_at = None
    for _ in range(200):
        p = route.point_at(along)
        tangent = route.locate(p).tangent
        sim.set_robot_state(RobotState(float(p[0]), float(p[1]), math.atan2(tangent[1], tangent[0]), 0.0, 0.0))
        seen = {t.track_id for t in sim.observe().tracks}
        distance = float(np.hypot(*(p - anchor)))
        if sim.crowd.holding[0]:
            assert 0 not in seen, "the held walker was seen"
        sim.advance(0.1)
        if sim.crowd.holding[0]:
            assert distance > hold_m
        elif released_at is None:
            released_at = distance
        along += 0.3
    assert released_at is not None and hold_m - 0.3 - 1e-9 <= released_at <= hold_m
    assert sim.metrics()["released_hidden"] == 1


def test_the_emergence_scenes_are_listed_and_take_the_hold_and_walker_speed() -> None:
    assert PlannerParams().human_top_speed_mps == EMERGE_SPEED_MPS
    for name in EMERGENCE_SCENES:
        assert name in SCENARIOS
        sc = make_scenario(name, seed=1000)
        emerging = [h for h in sc.placed if h.hold_until_within_m is not None]
        assert len(emerging) == 1 and emerging[0].hold_until_within_m == DEFAULT_HOLD_M
        assert emerging[0].oblivious and emerging[0].speed_mps == EMERGE_SPEED_MPS
        sc = make_scenario(name, seed=1001, hold_m=6.5, human_speed=0.75)
        emerging = [h for h in sc.placed if h.hold_until_within_m is not None]
        assert emerging[0].hold_until_within_m == 6.5 and emerging[0].speed_mps == 0.75
        assert sc.route[0] == sc.robot_start[:2] and sc.route[-1] == sc.goal_xy
        SimBackend(sc)
    starts = {make_scenario("emerge-door", seed=s).robot_start[0] for s in range(1000, 1004)}
    assert len(starts) == 4 and all(2.0 <= x <= 3.0 for x in starts)
    with pytest.raises(ScenarioError, match="hold_m"):
        make_scenario("doorways", hold_m=2.0)
    with pytest.raises(ScenarioError, match="hold_m"):
        make_scenario("emerge-door", hold_m=0.0)


def _drive_for(sim: SimBackend, seconds: float, v_mps: float) -> None:
    for _ in range(int(round(seconds / 0.1))):
        if sim.done:
            return
        sim.send(Command(v_mps, 0.0))
        sim.advance(0.1)


def test_a_robot_that_makes_no_progress_for_ten_seconds_is_stuck() -> None:
    sim = SimBackend(placed_scenario(()))
    _drive_for(sim, 30.0, 0.0)
    assert sim.outcome == "stuck" and sim.time_s == pytest.approx(STUCK_WINDOW_S, abs=0.051)
    assert sim.metrics()["success"] is False
    # 0.04 m/s makes 0.4 m in 10 s (< 0.5 m): stuck; 0.06 m/s makes 0.6 m: not.
    slow = SimBackend(placed_scenario(()))
    _drive_for(slow, 30.0, 0.04)
    assert slow.outcome == "stuck" and 0.04 * STUCK_WINDOW_S < STUCK_PROGRESS_M
    creeping = SimBackend(placed_scenario(()))
    _drive_for(creeping, 20.0, 0.06)
    assert not creeping.done
    # A dashboard goal is never given up on.
    parked = SimBackend(placed_scenario(()))
    parked.set_goal((20.0, -0.75))
    _drive_for(parked, 15.0, 0.0)
    assert not parked.done
