"""The scenes with hidden people: each hidden walker stays hidden until the stated moment."""

from __future__ import annotations

import numpy as np
import pytest

from planner.follow import FollowPlanner
from planner.state import Command, RobotState
from sim.backend import SimBackend
from sim.layouts import LAYOUTS, ROOM_WALL_M, offset_polyline
from sim.scenarios import SCENARIOS, make_scenario


def _seen_ids(backend: SimBackend) -> set[int]:
    return {t.track_id for t in backend.observe().tracks}


def _hold(backend: SimBackend, state: RobotState) -> None:
    backend.set_robot_state(state)
    backend.send(Command.stop())


def _walk(backend: SimBackend, seconds: float, hold: RobotState | None = None) -> list[tuple[dict[int, np.ndarray], set[int]]]:
    """Step ``seconds`` at 0.1 s with the robot held still; per tick (positions by id, seen ids)."""
    log = []
    for _ in range(int(round(seconds / 0.1))):
        if hold is not None:
            _hold(backend, hold)
        seen = _seen_ids(backend)
        c = backend.crowd
        log.append(({int(c.ids[i]): c.positions_W[i].copy() for i in np.flatnonzero(c.active)}, seen))
        backend.advance(0.1)
    return log


def test_the_four_scenarios_are_listed_and_take_the_common_overrides() -> None:
    for name in LAYOUTS:
        assert name in SCENARIOS
        sc = make_scenario(name, seed=3, human_speed=1.2, width_m=3.5, density=1.0)
        assert sc.width_m == 3.5 and sc.seed == 3 and sc.robot_by_sight
        assert sc.route[0] == sc.robot_start[:2] and sc.route[-1] == sc.goal_xy
        SimBackend(sc)  # builds: the crowd fits the world
    lead = make_scenario("occluded-oncoming", human_speed=0.4).placed[0]
    assert lead.role == "lead" and lead.speed_mps == 0.4


def test_occluded_oncoming_walkers_are_hidden_behind_the_slow_walker_until_close() -> None:
    """A robot following 1.5 m behind the slow walker does not see the oncoming walker
    entering camera range (12 m) in the passing lane; it sees it before they meet."""
    starts = set()
    for seed in range(4):
        sc = make_scenario("occluded-oncoming", seed=seed)
        starts.add(round(sc.placed[1].x_m, 1))
        if sc.placed[1].x_m < 25.0:
            break
    assert len(starts) > 1 or sc.placed[1].x_m < 25.0  # the seed sets the timing
    b = SimBackend(sc)
    lead_id, hidden_id = 0, 1
    first_seen_gap = None
    in_range_unseen = 0
    for _ in range(150):
        c = b.crowd
        lead = c.positions_W[lead_id]
        robot = RobotState(float(lead[0]) - 1.5, sc.robot_start[1], 0.0, float(c.velocities_W[lead_id, 0]))
        _hold(b, robot)
        seen = _seen_ids(b)
        gap = float(c.positions_W[hidden_id, 0] - robot.x_m)
        if c.active[hidden_id] and 9.5 < gap < 12.0 and hidden_id not in seen:
            in_range_unseen += 1
        if hidden_id in seen and first_seen_gap is None:
            first_seen_gap = gap
        if gap < 0:
            break
        b.advance(0.1)
    assert in_range_unseen > 0
    assert first_seen_gap is not None and 0.0 < first_seen_gap < 10.0


def _door_scenario() -> tuple[int, int]:
    """A seed of ``doorways`` with a walker who crosses the hallway, and that walker's index."""
    for seed in range(20):
        sc = make_scenario("doorways", seed=seed, density=0.0)
        for i, h in enumerate(sc.placed):
            if h.role == "door" and len(h.route) == 5 and h.route[1][0] <= 16.0:
                return seed, i
    raise AssertionError("no doorways seed in 0..19 has a crossing door walker")


def test_a_door_walker_is_hidden_in_its_room_then_steps_out_across_the_route() -> None:
    seed, i = _door_scenario()
    sc = make_scenario("doorways", seed=seed, density=0.0)
    b = SimBackend(sc, stuck_window_s=None)  # the robot is held still on purpose
    start = RobotState(*sc.robot_start)
    half = 0.5 * sc.width_m
    log = _walk(b, sc.placed[i].depart_s + 8.0, hold=start)
    in_room = [(pos[i], seen) for pos, seen in log if i in pos and abs(pos[i][1]) > half + ROOM_WALL_M + 0.5]
    assert in_room and all(i not in seen for _, seen in in_room)
    on_route = [pos[i] for pos, _ in log if i in pos and abs(pos[i][1] - sc.robot_start[1]) < 0.3]
    assert on_route, "the door walker never crossed the robot's lane"
    assert any(i in seen for _, seen in log)


def test_the_crossing_walkers_are_invisible_behind_the_corner_walls() -> None:
    sc = make_scenario("crossing", seed=2)
    b = SimBackend(sc, stuck_window_s=None)  # the robot is held still on purpose
    half = 0.5 * sc.width_m
    log = _walk(b, 12.0, hold=RobotState(*sc.robot_start))
    crossers = [k for k, h in enumerate(sc.placed) if h.role == "crosser"]
    for k in crossers:
        in_arm = [seen for pos, seen in log if k in pos and abs(pos[k][1]) > half + 0.5]
        assert in_arm and all(k not in seen for seen in in_arm)
        assert any(k in pos and abs(pos[k][1] - sc.robot_start[1]) < 0.3 for pos, _ in log)


def test_blind_corner_walkers_are_hidden_in_the_leg_and_come_round_it() -> None:
    sc = make_scenario("blind-corner", seed=0)
    b = SimBackend(sc, stuck_window_s=None)  # the robot is held still on purpose
    half = 0.5 * sc.width_m
    log = _walk(b, 25.0, hold=RobotState(10.0, sc.robot_start[1], 0.0))
    k = 0  # the first corner walker
    in_leg = [seen for pos, seen in log if k in pos and pos[k][1] > half + 0.5]
    assert in_leg and all(k not in seen for seen in in_leg)
    assert any(k in pos and pos[k][0] < 10.0 for pos, _ in log), "never came round the corner"
    assert any(k in seen for _, seen in log)


def test_the_follow_planner_drives_round_the_bend_to_the_goal() -> None:
    b = SimBackend("blind-corner", seed=1)
    planner = FollowPlanner()
    for _ in range(400):
        obs = b.observe()
        assert obs.route_W is not None
        b.send(planner.plan(obs).command)
        b.advance(0.1)
        if b.done:
            break
    assert b.outcome == "success"
    assert b.robot_state.y_m > 0.5 * b.scenario.width_m + 5.0


def test_straight_scenarios_keep_the_plain_goal_and_no_route() -> None:
    b = SimBackend("hallway-25", seed=0)
    obs = b.observe()
    assert obs.route_W is None and b.hallway.straight
    assert np.array_equal(obs.goal_W, np.array(b.scenario.goal_xy))


@pytest.mark.parametrize("offset", [0.3, -0.6])
def test_an_offset_polyline_stays_parallel_round_a_right_angle(offset: float) -> None:
    pts = ((0.0, 0.0), (5.0, 0.0), (5.0, 5.0))
    moved = np.array(offset_polyline(pts, offset))
    assert np.allclose(moved[0], (0.0, offset))
    assert np.allclose(moved[1], (5.0 - offset, offset))
    assert np.allclose(moved[2], (5.0 - offset, 5.0))
