"""Fast walkers closing in on a slowing robot from behind: legacy, yield (ETH/UCY-fitted) and blind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.state import Command
from sim import steering
from sim.backend import SimBackend
from sim.crowd import CrowdParams
from sim.forces import pair_geometry
from sim.scenarios import HumanSpec, make_scenario


def _brake_behind(rear_walkers: str, speed_mps: float = 3.0) -> tuple[float, str | None]:
    """Robot at 1 m/s brakes to a stop after 1 s; a walker 4 m behind in its lane. Smallest rear gap, outcome."""
    base = make_scenario("hallway-50", seed=0, density=0.0)
    walker = HumanSpec(2.0, -0.75, 1, speed_mps, -0.75)
    scenario = dataclasses.replace(
        base, placed=(walker,), crowd_humans=0, max_time_s=6.0, robot_start=(6.0, -0.75, 0.0),
        profile="hardware", rear_walkers=rear_walkers,
    )
    backend = SimBackend(scenario)
    gaps = []
    with backend:
        while not backend.done:
            backend.observe()
            backend.send(Command(1.0 if backend.time_s < 1.0 else 0.0, 0.0))
            backend.advance(0.1)
            s, crowd = backend.robot_state, backend.crowd
            if crowd.positions_W[0, 0] < s.x_m - 0.3:  # still behind the robot
                gaps.append(float(np.hypot(*(crowd.positions_W[0] - (s.x_m, s.y_m))) - 0.3 - crowd.radii_m[0]))
    return min(gaps), backend.outcome


@pytest.mark.parametrize("speed_mps", [2.5, 3.5])
def test_a_yielding_walker_keeps_its_clearance_behind_a_braking_robot(speed_mps: float) -> None:
    yield_gap, yield_outcome = _brake_behind("yield", speed_mps)
    legacy_gap, _ = _brake_behind("legacy", speed_mps)
    blind_gap, blind_outcome = _brake_behind("blind", speed_mps)
    assert yield_outcome == "timeout" and yield_gap > 0.3
    assert legacy_gap < yield_gap  # the old walkers come closer
    assert blind_outcome == "collision" and blind_gap < 0.01  # the stress arm runs into it


def test_a_slower_body_ahead_caps_the_walker_at_the_measured_onset() -> None:
    # A walker wanting 3 m/s, a body standing 5 m ahead in the same lane.
    positions = np.array([[0.0, 0.0], [5.0, 0.0]])
    velocities = np.array([[3.0, 0.0], [0.0, 0.0]])
    reach = np.full((2, 2), 0.6)
    pairs = pair_geometry(positions, velocities, None, None, np.ones((2, 2)), reach)
    caps, by_robot = steering.rear_yield_speeds(
        pairs, np.array([1.0, 1.0]), np.array([3.0, 0.0]), velocities, np.array([True, True])
    )
    expected = (5.0 - 0.6 - steering.YIELD_KEEP_SURFACE_M) / steering.YIELD_ONSET_TTC_S
    assert caps[0] == pytest.approx(expected)
    assert np.isinf(caps[1]) and not by_robot.any()
    speed, e = steering.capped_drive(np.array([3.0, 0.0]), np.array([[0.8, 0.6], [1.0, 0.0]]), np.ones(2), caps)
    assert speed[0] * e[0, 0] == pytest.approx(expected)  # along capped
    assert speed[0] * e[0, 1] == pytest.approx(1.8)  # sideways kept: it can still step aside


def test_unknown_rear_walkers_is_named() -> None:
    with pytest.raises(ValueError, match="rear_walkers"):
        CrowdParams(rear_walkers="polite")
