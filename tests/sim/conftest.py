"""Helpers for simulator tests: hand-placed scenarios and scripted drivers."""

from __future__ import annotations

import dataclasses

import pytest

from sim.scenarios import HumanSpec, Scenario, make_scenario


def placed_scenario(
    humans: tuple[HumanSpec, ...],
    *,
    robot_start: tuple[float, float, float] = (2.0, -0.75, 0.0),
    length_m: float = 25.0,
    width_m: float = 3.0,
    max_time_s: float = 30.0,
) -> Scenario:
    """An ``overtake``-based scenario with exactly ``humans`` and no random crowd."""
    base = make_scenario("overtake", width_m=width_m)
    return dataclasses.replace(
        base,
        placed=humans,
        crowd_humans=0,
        robot_start=robot_start,
        length_m=length_m,
        goal_xy=(length_m - 1.0, robot_start[1]),
        max_time_s=max_time_s,
    )


@pytest.fixture
def walker() -> HumanSpec:
    """A human walking +x at 1 m/s in the right-hand lane, 3 m ahead of the default robot start."""
    return HumanSpec(x_m=5.0, y_m=-0.75, direction=1, speed_mps=1.0, lane_y_m=-0.75, role="lead")
