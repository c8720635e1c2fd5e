"""The JuPedSim crowd (``--crowd-model jupedsim``): pedestrians walk, avoid the robot, leave and re-enter,
depart on routes through the scenario's areas, copy for the panic fork, and run whole episodes."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

pytest.importorskip("jupedsim", reason="the jupedsim wheel is not installed (the 'jupedsim' extra)")

from app.cli import main  # noqa: E402
from experiments.episode import run_episode  # noqa: E402
from sim.backend import SimBackend  # noqa: E402
from sim.jupedsim_crowd import JuPedSimCrowd, walkable_polygon  # noqa: E402
from sim.scenarios import ScenarioError, make_scenario, with_crowd_model  # noqa: E402
from sim.world import Hallway  # noqa: E402

DT = 0.05


def _one_walker(x: float = 2.0, lane: float = -0.75, speed: float = 1.0, direction: int = 1,
                length: float = 25.0) -> JuPedSimCrowd:
    return JuPedSimCrowd(
        Hallway(length, 3.0), np.array([[x, lane]]), np.array([float(direction)]), np.array([speed]),
        np.array([lane]), np.array([0.25]), np.random.default_rng(0),
    )


def test_a_walker_walks_its_lane_at_its_desired_speed() -> None:
    crowd = _one_walker()
    for _ in range(100):  # 5 s, no robot
        crowd.step(DT)
    x, y = crowd.positions_W[0]
    assert 6.5 < x < 7.1  # 1 m/s for 5 s from x = 2, after JuPedSim's start-up
    assert y == pytest.approx(-0.75, abs=0.01)
    assert crowd.velocities_W[0, 0] == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("robot_speed", [0.0, -0.5])
def test_a_walker_avoids_a_standing_or_oncoming_robot_in_its_lane(robot_speed: float) -> None:
    """The same walker goes straight through the robot's spot without it, and round the robot with it."""
    alone = _one_walker()
    crowd = _one_walker()
    robot = np.array([9.0, -0.75])
    gaps, lateral, alone_y = [], [], []
    for _ in range(300):
        robot = robot + np.array([robot_speed * DT, 0.0])
        crowd.step(DT, robot, np.array([robot_speed, 0.0]), 0.3)
        alone.step(DT)
        gaps.append(float(np.hypot(*(crowd.positions_W[0] - robot))) - 0.55)
        lateral.append(abs(float(crowd.positions_W[0, 1]) + 0.75))
        alone_y.append(abs(float(alone.positions_W[0, 1]) + 0.75))
    assert min(gaps) > 0.0  # never touched the robot
    assert max(lateral) > 0.3  # stepped aside
    assert max(alone_y) < 0.01  # and without the robot it would not have
    assert crowd.positions_W[0, 0] > robot[0] + 1.0  # and got past it
    assert crowd.robot_lag_m < 1e-9  # the robot agent covered the robot's path exactly


def test_walkers_leave_at_their_exit_end_and_re_enter_with_a_new_id() -> None:
    crowd = _one_walker(x=9.0, speed=1.5, length=10.0)
    trace = []
    for _ in range(80):
        crowd.step(DT)
        trace.append((int(crowd.ids[0]), float(crowd.positions_W[0, 0])))
    ids = [i for i, _ in trace]
    assert ids[0] == 0 and ids[-1] == 1 and ids == sorted(ids)
    k = ids.index(1)
    assert trace[k - 1][1] > 9.5  # left at the far end...
    assert trace[k][1] == pytest.approx(0.25)  # ...and came back in at the entry end
    assert crowd.active[0]


def test_routed_walkers_depart_on_time_and_walk_through_the_scenarios_areas() -> None:
    sc = with_crowd_model(make_scenario("crossing", seed=3), "jupedsim")
    backend = SimBackend(sc, stuck_window_s=None)
    crowd = backend.crowd
    assert isinstance(crowd, JuPedSimCrowd)
    depart = crowd.depart_s.copy()
    starts = [tuple(r[0]) for r in crowd.routes if r is not None]
    first_seen = np.full(crowd.size, np.nan)
    ys = [[] for _ in range(crowd.size)]
    for _ in range(300):  # 15 s with the robot standing at its start
        backend.advance(DT)
        for i in np.flatnonzero(crowd.active):
            if np.isnan(first_seen[i]):
                first_seen[i] = backend.time_s
            ys[i].append(float(crowd.positions_W[i, 1]))
    for i in range(crowd.size):
        assert depart[i] - 1e-9 <= first_seen[i] <= depart[i] + 3.0  # on time, or once there was room
        # Each crosser walked from one arm of the cross corridor into the other.
        assert min(ys[i]) < -2.0 and max(ys[i]) > 2.0, starts[i]


def test_the_walkable_area_is_the_areas_and_the_hallway() -> None:
    sc = make_scenario("doorways")
    hallway = Hallway(sc.length_m, sc.width_m, sc.obstacles, sc.areas, sc.open_ends)
    poly = walkable_polygon(hallway)
    from shapely import Point

    assert poly.contains(Point(8.0, 3.5))  # inside a room behind the first door
    assert not poly.contains(Point(6.0, 1.6))  # the wall between hallway and rooms
    assert poly.contains(Point(-1.5, 0.0)) and not poly.contains(Point(-2.5, 0.0))  # an open end, 2 m on


def test_a_copy_goes_on_as_the_original() -> None:
    crowd = _one_walker()
    robot = np.array([9.0, -0.75])
    for _ in range(40):
        crowd.step(DT, robot, np.zeros(2), 0.3)
    twin = copy.deepcopy(crowd)
    for _ in range(60):
        crowd.step(DT, robot, np.zeros(2), 0.3)
        twin.step(DT, robot, np.zeros(2), 0.3)
    np.testing.assert_allclose(twin.positions_W, crowd.positions_W, atol=1e-9)


def test_scenes_with_held_walkers_are_refused() -> None:
    with pytest.raises(ScenarioError, match="held or oblivious"):
        with_crowd_model(make_scenario("emerge-door"), "jupedsim")
    with pytest.raises(ScenarioError, match="unknown crowd model"):
        with_crowd_model(make_scenario("hallway-25"), "pysocialforce")


def test_a_short_hallway_episode_and_run_crowd_model(capsys: pytest.CaptureFixture[str]) -> None:
    result = run_episode("hallway-25", "peek", seed=1000, crowd_model="jupedsim", max_time_s=4.0)
    assert result.metrics["crowd_model"] == "jupedsim" and result.metrics["stack"] == "shipped"
    assert result.metrics["ticks"] == 40
    assert "crowd_model" not in run_episode("hallway-25", "follow", seed=1000, max_time_s=1.0).metrics
    code = main(["run", "--scenario", "hallway-25", "--planner", "follow", "--crowd-model", "jupedsim",
                 "--max-time", "2", "--json"])
    assert code == 0
    assert json.loads(capsys.readouterr().out)["crowd_model"] == "jupedsim"


def test_serve_builds_its_world_with_the_crowd_model_and_keeps_it_across_resets() -> None:
    from app.cli import build_parser
    from app.web.server import settings_from_args

    settings = settings_from_args(build_parser().parse_args(["serve", "--crowd-model", "jupedsim", "--scenario", "crossing"]))
    assert settings.crowd_model == "jupedsim"
    world = SimBackend.from_settings(settings)
    assert isinstance(world.crowd, JuPedSimCrowd) and world.missions
    world.reset(scenario="doorways", seed=4)
    assert isinstance(world.crowd, JuPedSimCrowd) and world.scenario.name == "doorways"
    with pytest.raises(ScenarioError, match="held or oblivious"):
        world.reset(scenario="emerge-door")
    assert world.scenario.name == "doorways"  # a refused reset changes nothing
    default = settings_from_args(build_parser().parse_args(["serve"]))
    assert default.crowd_model == "social-force"
    assert not isinstance(SimBackend.from_settings(default).crowd, JuPedSimCrowd)


def test_a_sweep_episode_carries_its_crowd_model_in_its_key_and_its_run() -> None:
    from experiments.sweeps.config import EpisodeConfig
    from experiments.sweeps.runner import run_one

    plain = EpisodeConfig("hallway-25", "follow", 1000, max_time_s=1.0)
    jps = EpisodeConfig("hallway-25", "follow", 1000, max_time_s=1.0, crowd_model="jupedsim")
    assert "crowd_model" not in plain.to_dict() and jps.to_dict()["crowd_model"] == "jupedsim"
    assert plain.key != jps.key and EpisodeConfig.from_dict(jps.to_dict()) == jps
    out = run_one(jps.to_dict())
    assert not out["error"] and out["metrics"]["crowd_model"] == "jupedsim"
