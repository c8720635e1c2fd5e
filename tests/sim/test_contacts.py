"""Contacts by the robot's motion (at fault, at rest, other moving), which ones end an episode, and exposure."""

from __future__ import annotations

import numpy as np
import pytest

from planner.state import Command, RobotState
from sim.backend import SimBackend
from sim.exposure import ExposureMeter, braking_arc
from sim.metrics import EpisodeMetrics
from sim.scenarios import HumanSpec
from tests.scenes import placed_scenario


def _step(m: EpisodeMetrics, human_x: float, robot_v: tuple[float, float]) -> None:
    """One 0.05 s step: robot at the origin moving at ``robot_v``, one human (id 0) on the x axis."""
    m.update(
        0.05, np.zeros(2), 0.0, np.array(robot_v), 0.3, np.array([0]), np.array([[human_x, 0.0]]),
        np.zeros((1, 2)), np.array([0.25]), np.zeros((1, 2)), False,
    )


def test_two_separate_overlaps_are_two_contacts_each_classified_at_its_first_step() -> None:
    m = EpisodeMetrics(np.array([20.0, 0.0]))
    touching, apart = 0.5, 1.0
    # At rest at the first step of the first run, then moving towards the person: still one contact, at rest.
    for x, v in [(apart, (0.0, 0.0)), (touching, (0.05, 0.0)), (touching, (1.0, 0.0)), (touching, (1.0, 0.0)),
                 (apart, (1.0, 0.0)), (apart, (1.0, 0.0)), (touching, (1.0, 0.0)), (touching, (0.0, 0.0))]:
        _step(m, x, v)
    d = m.as_dict()
    assert (d["at_rest_contacts"], d["at_fault_contacts"], d["other_moving_contacts"]) == (1, 1, 0)
    assert d["collisions_human"] == 2 and m.moving_contacts == 1


def test_a_robot_moving_away_or_sideways_when_touched_is_neither_at_fault_nor_at_rest() -> None:
    m = EpisodeMetrics(np.array([20.0, 0.0]))
    _step(m, 0.5, (-0.8, 0.0))  # backing away from the person
    _step(m, 1.0, (0.0, 0.0))
    _step(m, 0.5, (0.0, 1.0))  # sliding past sideways
    _step(m, 1.0, (0.0, 0.0))
    _step(m, 0.5, (0.09, 0.5))  # mostly sideways: 0.09 m/s towards them is below 0.1
    assert (m.at_fault_contacts, m.at_rest_contacts, m.other_moving_contacts) == (0, 0, 3)
    assert m.moving_contacts == 3


def _stand_for(sim: SimBackend, seconds: float) -> None:
    for _ in range(int(round(seconds / 0.1))):
        if sim.done:
            return
        sim.send(Command.stop())
        sim.advance(0.1)


def test_a_person_walking_into_a_stopped_robot_is_an_at_rest_contact_and_the_episode_goes_on() -> None:
    walker = HumanSpec(8.0, -0.75, -1, 1.0, -0.75, route=((8.0, -0.75), (-1.0, -0.75)), oblivious=True)
    sim = SimBackend(placed_scenario((walker,), robot_start=(3.0, -0.75, 0.0)), stuck_window_s=None)
    _stand_for(sim, 8.0)
    m = sim.metrics()
    assert (m["at_rest_contacts"], m["at_fault_contacts"], m["other_moving_contacts"]) == (1, 0, 0)
    assert m["collisions_human"] == 1
    assert not sim.done and sim.outcome is None and sim.time_s == pytest.approx(8.0)


def test_driving_into_a_standing_person_is_at_fault_and_ends_the_episode() -> None:
    person = HumanSpec(6.0, -0.75, 1, 0.0, -0.75)
    sim = SimBackend(placed_scenario((person,)))
    for _ in range(60):
        if sim.done:
            break
        sim.send(Command(1.5, 0.0))
        sim.advance(0.1)
    m = sim.metrics()
    assert sim.outcome == "collision" and m["success"] is False
    assert (m["at_fault_contacts"], m["at_rest_contacts"], m["other_moving_contacts"]) == (1, 0, 0)


def test_the_braking_arc_stops_at_the_braking_distance_on_its_curve() -> None:
    straight = braking_arc(RobotState(1.0, 2.0, 0.0, 2.0, 0.0), 2.0, np.array([0.0, 0.5, 1.0, 3.0]))
    assert straight == pytest.approx(np.array([[1.0, 2.0], [1.75, 2.0], [2.0, 2.0], [2.0, 2.0]]))
    # Curvature omega / v = 1 and a braking distance v^2 / (2 a) = pi / 2: a quarter circle of radius 1.
    v = float(np.sqrt(np.pi * 2.0))
    end = braking_arc(RobotState(0.0, 0.0, 0.0, v, v), 2.0, np.array([10.0]))
    assert end[0] == pytest.approx([1.0, 1.0], abs=1e-9)


def test_exposure_is_braking_into_a_hidden_persons_reachable_disc_while_moving() -> None:
    """Robot at 2 m/s braking at 2 m/s^2 (stops at 1 m after 1 s), bound 1.5 m/s, radii 0.3 + 0.25.

    Centre distance at t: d0 - (2t - t^2); the disc reaches 0.55 + 1.5 t. At d0 = 3.0 they meet at
    t = 0.97 s (< 1 s, still moving): exposed. At d0 = 3.2 the closest margin is 0.15 m at the stop: not.
    """
    meter = ExposureMeter(brake_mps2=2.0, bound_mps=1.5)
    moving = RobotState(0.0, 0.0, 0.0, 2.0, 0.0)
    radius = np.array([0.25])
    assert meter.exposed(moving, 0.3, np.array([[3.0, 0.0]]), radius)
    assert not meter.exposed(moving, 0.3, np.array([[3.2, 0.0]]), radius)
    # At rest nothing is exposure, whoever is near (passive safety allows contact at rest).
    assert not meter.exposed(RobotState(0.0, 0.0, 0.0, 0.0, 0.0), 0.3, np.array([[0.6, 0.0]]), radius)
    # Only hidden people count: the same person seen in the latest update adds nothing.
    ids, where, active = np.array([7]), np.array([[3.0, 0.0]]), np.array([True])
    meter.observe(np.array([7]))
    meter.step(0.05, moving, 0.3, ids, where, radius, active)
    assert meter.exposure_s == 0.0
    meter.observe(np.array([], dtype=np.int64))
    meter.step(0.05, moving, 0.3, ids, where, radius, active)
    meter.step(0.05, moving, 0.3, ids, where, radius, np.array([False]))  # parked slots are nobody
    assert meter.exposure_s == pytest.approx(0.05)


def test_exposure_accumulates_only_while_a_hidden_walker_is_within_reach_of_the_contingency() -> None:
    """Driving at 2 m/s past a held walker behind the room wall of ``emerge-door`` at the door: exposed near it only."""
    from sim.scenarios import make_scenario

    sim = SimBackend(make_scenario("emerge-door", seed=1000, hold_m=0.5), stuck_window_s=None)
    exposed_x = []
    for _ in range(200):
        s = sim.robot_state
        if s.x_m > 20.0 or sim.done:
            break
        before = sim.metrics()["exposure_s"]
        sim.observe()
        sim.send(Command(2.0, 0.0))
        sim.advance(0.1)
        if sim.metrics()["exposure_s"] > before:
            exposed_x.append(s.x_m)
    assert exposed_x and 10.0 < min(exposed_x) and max(exposed_x) < 16.0
