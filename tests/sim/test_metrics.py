"""Episode metrics: path changes (counterfactual), personal space, jerk, irregularity, rear dodges."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from planner.state import Command
from sim.backend import SimBackend
from sim.metrics import PERSONAL_SPACE_M, EpisodeMetrics
from sim.scenarios import HumanSpec, make_scenario
from tests.scenes import placed_scenario


def _overtake(walker: HumanSpec, lane_y: float, cut_in: bool) -> dict[str, Any]:
    """Pass the walker at 2.5 m/s in a lane at ``lane_y``; optionally cut in just ahead and slow down."""
    sim = SimBackend(placed_scenario((walker,), robot_start=(2.0, lane_y, 0.0)), stop_on_collision=False)
    cutting = False
    for _ in range(100):
        s = sim.robot_state
        if cut_in and (cutting or s.x_m > sim.humans_W[0, 0] + 0.6):
            cutting = True
            in_lane = s.y_m <= -0.6
            cmd = Command(0.6 if in_lane else 1.2, 4.0 * ((0.0 if in_lane else -1.0) - s.theta_rad))
        else:
            cmd = Command(2.5, -2.0 * (s.y_m - lane_y) - 2.0 * s.theta_rad)
        sim.send(cmd)
        sim.advance(0.1)
        if sim.done:
            break
    return sim.metrics()


def test_cutting_in_front_of_a_human_counts_a_path_change(walker: HumanSpec) -> None:
    m = _overtake(walker, lane_y=0.75, cut_in=True)
    assert m["human_path_changes"] == 1
    assert m["collisions_human"] == 0


@pytest.mark.parametrize("lane_y", [0.75, 1.0])
def test_passing_at_a_distance_does_not(walker: HumanSpec, lane_y: float) -> None:
    m = _overtake(walker, lane_y=lane_y, cut_in=False)
    assert m["success"] is True
    assert m["human_path_changes"] == 0
    assert m["personal_space_violations"] == 0


def _step(m: EpisodeMetrics, x: float, dt: float = 0.1, human_x: float = 5.0) -> None:
    m.update(
        dt,
        np.array([x, 0.0]),
        0.0,
        np.array([1.0, 0.0]),
        0.3,
        np.array([0]),
        np.array([[human_x, 0.0]]),
        np.zeros((1, 2)),
        np.array([0.25]),
        np.zeros((1, 2)),
        False,
    )


def test_personal_space_entries_are_counted_once_per_entry() -> None:
    m = EpisodeMetrics(np.array([20.0, 0.0]))
    inside_x = 5.0 - 0.55 - PERSONAL_SPACE_M + 0.2  # gap 0.3 m
    outside_x = 5.0 - 0.55 - PERSONAL_SPACE_M - 0.5  # gap 1.0 m
    for x in [outside_x] * 3 + [inside_x] * 10 + [outside_x] * 3 + [inside_x] * 5:
        _step(m, x)
    d = m.as_dict()
    assert d["personal_space_violations"] == 2
    assert d["time_in_personal_space_s"] == pytest.approx(1.5)
    assert d["min_distance_m"] == pytest.approx(0.3)
    assert d["collisions_human"] == 0


def test_a_new_human_in_a_reused_slot_is_a_new_entry() -> None:
    m = EpisodeMetrics(np.array([20.0, 0.0]))
    for hid in (0, 0, 1, 1):
        m.update(0.1, np.array([4.0, 0.0]), 0.0, np.zeros(2), 0.3, np.array([hid]), np.array([[4.9, 0.0]]), np.zeros((1, 2)), np.array([0.25]), np.zeros((1, 2)), False)
    assert m.personal_space_violations == 2


def test_smooth_straight_driving_has_no_jerk_or_irregularity() -> None:
    m = EpisodeMetrics(np.array([20.0, 0.0]))
    for k in range(20):
        _step(m, 0.1 * k, human_x=100.0)
    d = m.as_dict()
    assert d["jerk"] == pytest.approx(0.0)
    assert d["path_irregularity"] == pytest.approx(0.0)
    assert d["path_length_m"] == pytest.approx(1.9)


def test_weaving_is_irregular_and_jerky() -> None:
    sim = SimBackend(placed_scenario(()), stop_on_collision=False)
    for k in range(60):
        sim.send(Command(1.5, 1.5 if (k // 10) % 2 == 0 else -1.5))
        sim.advance(0.1)
    d = sim.metrics()
    assert d["path_irregularity"] > 0.3
    assert d["jerk"] > 0.5


def test_swerving_while_a_faster_human_closes_from_behind_is_a_rear_dodge() -> None:
    runner = HumanSpec(x_m=0.5, y_m=-0.75, direction=1, speed_mps=2.0, lane_y_m=-0.75)
    sim = SimBackend(placed_scenario((runner,), robot_start=(3.0, -0.75, 0.0)), stop_on_collision=False)
    for _ in range(15):
        s = sim.robot_state
        swerve = sim.humans_W[0, 0] > s.x_m - 2.0
        sim.send(Command(0.8, 1.5 if swerve and s.y_m < 0.3 else -2.0 * s.theta_rad))
        sim.advance(0.1)
    assert sim.metrics()["rear_dodges"] == 1


def test_no_rear_dodge_without_a_human_behind() -> None:
    sim = SimBackend(placed_scenario(()), stop_on_collision=False)
    for _ in range(15):
        sim.send(Command(0.8, 1.5))
        sim.advance(0.1)
    assert sim.metrics()["rear_dodges"] == 0


def test_a_rear_dodge_is_read_along_a_bent_route() -> None:
    """Up the leg of an L-bend, "behind" and "sideways" follow the route, not the x axis."""
    import numpy as np

    from sim.metrics import EpisodeMetrics
    from sim.route import Route

    route = Route(((0.0, 0.0), (10.0, 0.0), (10.0, 10.0)))
    counts = []
    for bent in (route, None):
        m = EpisodeMetrics(np.array([10.0, 10.0]), route=bent)
        for _ in range(3):
            m.update(
                0.1,
                np.array([10.0, 3.0]),
                float(np.pi / 2),
                np.array([-0.6, 1.0]),  # up the leg, sliding sideways at 0.6 m/s
                0.3,
                np.array([7]),
                np.array([[10.0, 1.2]]),  # 1.8 m behind along the leg
                np.array([[0.0, 2.5]]),  # closing in from behind
                np.array([0.25]),
                np.zeros((1, 2)),
                False,
            )
        counts.append(m.rear_dodges)
    assert counts == [1, 0]


def test_a_walker_who_runs_into_a_moving_robot_from_behind_is_a_contact() -> None:
    # The robot drives on at 1 m/s; a 1.6 m/s walker who ignores it ("blind") closes from 2 m
    # behind. The crowd's projection pushes them back out of the robot each step and the robot
    # moves on before the next check, so only the gap before the projection shows the contact.
    base = make_scenario("hallway-50", seed=0, density=0.0)
    walker = HumanSpec(2.0, -0.75, 1, 1.6, -0.75)
    scenario = dataclasses.replace(
        base, placed=(walker,), crowd_humans=0, max_time_s=8.0, robot_start=(4.0, -0.75, 0.0),
        profile="hardware", rear_walkers="blind",
    )
    sim = SimBackend(scenario, stop_on_collision=False)
    with sim:
        while not sim.done:
            sim.observe()
            sim.send(Command(1.0, 0.0))
            sim.advance(0.1)
    m = sim.metrics()
    assert m["collisions_human"] == 1
    assert m["min_distance_m"] <= 0.0
