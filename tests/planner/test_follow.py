"""The ``follow`` planner: follows whoever is ahead at a safe gap, stays in its lane, never passes."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.episode import run_episode
from planner.follow import FollowPlanner
from planner.registry import make_planner
from planner.state import Maneuver, Planner
from sim.backend import SimBackend
from sim.scenarios import HumanSpec
from tests.scenes import placed_scenario


def _walker(speed: float, x: float = 5.0) -> HumanSpec:
    return HumanSpec(x_m=x, y_m=-0.75, direction=1, speed_mps=speed, lane_y_m=-0.75, role="lead")


def _run(sim: SimBackend, planner: Planner, seconds: float) -> list[tuple[float, float, float, float, str]]:
    """Closed loop; rows (robot x, robot y, robot v, walker x, label)."""
    rows = []
    for _ in range(int(seconds / 0.1)):
        result = planner.plan(sim.observe())
        sim.send(result.command)
        sim.advance(0.1)
        s = sim.robot_state
        wx = float(sim.humans_W[0, 0]) if len(sim.humans_W) else np.inf
        rows.append((s.x_m, s.y_m, s.v_mps, wx, str(result.maneuver)))
        if sim.done:
            break
    return rows


def test_it_is_registered_and_follows_the_planner_protocol() -> None:
    planner = make_planner("follow", standoff_m=1.0)
    assert isinstance(planner, Planner) and planner.name == "follow"
    with pytest.raises(ValueError, match="unknown follow parameter"):
        FollowPlanner(warp=True)


def test_it_settles_behind_a_slow_walker_at_their_speed_and_never_passes() -> None:
    sim = SimBackend(placed_scenario((_walker(0.6),)), stop_on_collision=False)
    rows = _run(sim, FollowPlanner(), 20.0)
    xs, ys, vs, wxs, labels = zip(*rows, strict=True)
    assert all(x < wx for x, wx in zip(xs, wxs, strict=True))
    assert np.mean(vs[-30:]) == pytest.approx(0.6, abs=0.08)
    gaps = np.array(wxs) - np.array(xs) - 0.55
    assert gaps.min() > 0.5
    assert max(abs(y + 0.75) for y in ys) < 0.1
    assert labels[-1] == Maneuver.FOLLOW
    m = sim.metrics()
    assert m["collisions_human"] == 0 and m["human_path_changes"] == 0


def test_it_stops_short_of_a_standing_human() -> None:
    sim = SimBackend(placed_scenario((_walker(0.0, x=9.0),)), stop_on_collision=False)
    rows = _run(sim, FollowPlanner(), 15.0)
    assert rows[-1][2] < 0.05
    assert rows[-1][4] == Maneuver.STOP
    assert sim.metrics()["collisions_human"] == 0
    assert 9.0 - rows[-1][0] - 0.55 > 0.5


def test_it_cruises_at_top_speed_in_an_empty_hallway_to_the_goal() -> None:
    result = run_episode(placed_scenario(()), "follow")
    m = result.metrics
    assert m["success"] is True
    assert result.trajectory[:, 3].max() == pytest.approx(3.0, abs=0.01)
    assert m["time_in_cruise_s"] > 0.9 * m["elapsed_s"]


def test_it_uses_the_hardware_profile_speed() -> None:
    result = run_episode("demo-pass-slowing", "follow", max_time_s=10.0)
    assert result.trajectory[:, 3].max() <= 1.0 + 1e-9


def test_no_goal_means_stop() -> None:
    sim = SimBackend("overtake")
    sim.set_goal(None)
    result = FollowPlanner().plan(sim.observe())
    assert result.maneuver == Maneuver.STOP and result.command.v_mps == 0.0 and result.reason


def test_it_slows_down_behind_the_walker_who_slows_in_demo_pass_slowing() -> None:
    sim = SimBackend("demo-pass-slowing")
    rows = _run(sim, FollowPlanner(), 16.0)
    speeds = np.array([r[2] for r in rows])
    assert speeds[40:60].mean() > 0.6  # following at about 0.8 m/s before the walker slows at 6 s
    assert speeds[-20:].mean() < 0.3  # then at their 0.2 m/s
    assert sim.metrics()["collisions_human"] == 0
