"""Scenarios by name, their defaults, and clear errors for bad parameters."""

from __future__ import annotations

import pytest

from sim.backend import SimBackend
from sim.emergence import EMERGENCE_SCENES
from sim.layouts import LAYOUTS
from sim.scenarios import GOAL_MARGIN_M, SCENARIOS, ScenarioError, make_scenario

#: The paper's hallway trials; the scenes of ``sim.layouts`` (doors, corners) and the forced-emergence
#: scenes of ``sim.emergence`` start otherwise.
HALLWAY_TRIALS = tuple(name for name in SCENARIOS if name not in LAYOUTS and name not in EMERGENCE_SCENES)


@pytest.mark.parametrize("name", HALLWAY_TRIALS)
def test_every_scenario_starts_the_robot_behind_a_human_walking_its_way(name: str) -> None:
    sim = SimBackend(name, seed=1)
    obs = sim.observe()
    robot = obs.robot
    assert robot.x_m == pytest.approx(2.0)
    assert obs.goal_W is not None and obs.goal_W[0] == pytest.approx(sim.hallway_length_m - GOAL_MARGIN_M) == pytest.approx(sim.hallway_length_m - 1.0)
    ahead = [
        (p, v)
        for p, v in zip(sim.humans_W, sim.human_velocities_W, strict=True)
        if 0 < p[0] - robot.x_m < 3.0 and abs(p[1] - robot.y_m) < 0.3
    ]
    assert ahead, "no human ahead of the robot in its lane"
    assert ahead[0][1][0] >= 0.0
    assert obs.v_max_mps == (1.0 if name.startswith("demo-") else 3.0)


def test_unknown_names_list_the_valid_ones() -> None:
    with pytest.raises(ScenarioError) as err:
        make_scenario("hallway-7")
    for name in SCENARIOS:
        assert name in str(err.value)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"human_speed": -0.5}, "human_speed"),
        ({"human_speed": 9.0}, "human_speed"),
        ({"width_m": 0.5}, "width_m"),
        ({"density": -1.0}, "density"),
        ({"width_m": 500.0}, "width_m"),
        ({"human_speed": float("nan")}, "human_speed"),
        ({"seed": -3}, "seed"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict[str, float], word: str) -> None:
    with pytest.raises(ScenarioError, match=word):
        make_scenario("hallway-25", **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["laned", "demo-follow"])
def test_scenarios_that_need_a_crowd_refuse_zero_density(name: str) -> None:
    with pytest.raises(ScenarioError, match="density"):
        make_scenario(name, density=0.0)


def test_a_crowd_that_does_not_fit_is_refused() -> None:
    with pytest.raises(ScenarioError, match="density"):
        SimBackend("hallway-25", density=20.0, width_m=1.0)


def test_overrides_reach_the_world() -> None:
    sim = SimBackend("hallway-50", seed=2, human_speed=0.0, width_m=4.0, density=1.0)
    assert sim.hallway_width_m == 4.0
    assert len(sim.humans_W) == 1 + 5
    assert sim.human_velocities_W.max() == 0.0


def test_overtake_has_one_slow_walker_and_an_empty_passing_lane() -> None:
    sc = make_scenario("overtake")
    assert sc.total_humans == 1 and sc.placed[0].speed_mps == 0.5


def test_laned_traffic_moves_one_way_at_varying_speeds() -> None:
    sim = SimBackend("laned", seed=0)
    assert (sim.crowd.directions > 0).all()
    assert len(set(sim.crowd.desired_speeds_mps.round(3))) >= 2


def test_demo_oncoming_hides_the_oncoming_walker_at_the_start() -> None:
    sim = SimBackend("demo-oncoming")
    obs = sim.observe()
    oncoming = [i for i, v in enumerate(sim.human_velocities_W) if v[0] < 0]
    assert len(oncoming) == 1
    assert sim.human_ids[oncoming[0]] not in {t.track_id for t in obs.tracks}
