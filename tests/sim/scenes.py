"""Hand-placed scenarios for behaviour tests."""

from __future__ import annotations

import dataclasses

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
