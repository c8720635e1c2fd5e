"""``robot_rear_contacts``: a rear contact counts as robot-caused only after the robot braked or dodged."""

from __future__ import annotations

import dataclasses

from experiments.episode import run_episode
from experiments.rear_contacts import RearContactMeter
from planner.state import Command, Maneuver, Observation, PlanResult
from sim.backend import SimBackend
from sim.scenarios import HumanSpec, Scenario, make_scenario


def _walker_behind(speed_mps: float = 3.0, rear_walkers: str = "blind") -> Scenario:
    base = make_scenario("hallway-50", seed=0, density=0.0)
    walker = HumanSpec(2.0, -0.75, 1, speed_mps, -0.75)
    return dataclasses.replace(
        base, placed=(walker,), crowd_humans=0, max_time_s=6.0, robot_start=(6.0, -0.75, 0.0),
        profile="hardware", rear_walkers=rear_walkers,
    )


def _drive(scenario: Scenario, brake_at_s: float | None) -> RearContactMeter:
    backend = SimBackend(scenario)
    meter = RearContactMeter(0.1)
    with backend:
        while not backend.done:
            backend.observe()
            braking = brake_at_s is not None and backend.time_s >= brake_at_s
            backend.send(Command(0.0 if braking else 1.0, 0.0))
            backend.advance(0.1)
            meter.tick(backend)
    return meter


def test_braking_in_front_of_a_walker_who_does_not_yield_is_a_robot_caused_rear_contact() -> None:
    meter = _drive(_walker_behind(), brake_at_s=1.0)
    assert (meter.rear_contacts, meter.robot_rear_contacts) == (1, 1)


def test_a_walker_who_runs_into_a_steady_robot_is_a_rear_contact_the_robot_did_not_cause() -> None:
    meter = _drive(_walker_behind(), brake_at_s=None)
    assert (meter.rear_contacts, meter.robot_rear_contacts) == (1, 0)


def test_a_yielding_walker_makes_no_rear_contact_and_episodes_report_both_counts() -> None:
    meter = _drive(_walker_behind(rear_walkers="yield"), brake_at_s=1.0)
    assert (meter.rear_contacts, meter.robot_rear_contacts) == (0, 0)

    class Brake:
        name = "brake"

        def reset(self) -> None:
            pass

        def plan(self, obs: Observation) -> PlanResult:
            return PlanResult(command=Command(1.0 if obs.time_s < 1.0 else 0.0, 0.0), maneuver=Maneuver.CRUISE)

    result = run_episode(_walker_behind(rear_walkers="legacy"), Brake(), rear_walkers="blind")
    assert result.metrics["robot_rear_contacts"] == 1 and result.metrics["collisions_human"] == 1
