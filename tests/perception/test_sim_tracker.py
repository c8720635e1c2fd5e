"""The tracker inside the simulator: the planner's tracks, obstacles from missed people, ``run --perception``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main
from experiments.episode import run_episode
from perception import FaultParams, PerceptionConfig
from planner.config import PlannerParams
from planner.failsafe import FailsafeLimits, travel_time_field
from planner.mapping import build_costmap, map_bounds
from planner.state import Command, Observation, Planner, PlanResult
from sim.backend import SimBackend
from sim.scenarios import HumanSpec
from tests.scenes import placed_scenario

WALKER = HumanSpec(x_m=6.0, y_m=0.75, direction=-1, speed_mps=1.0, lane_y_m=0.75, role="oncoming")


def _tracker(**faults: float) -> PerceptionConfig:
    base = FaultParams.none()
    return PerceptionConfig(mode="tracker", faults=FaultParams(**{**base.__dict__, **faults}))


def _observe(sim: SimBackend, ticks: int) -> list[Observation]:
    out = []
    for _ in range(ticks):
        out.append(sim.observe())
        sim.send(Command(0.0, 0.0))
        sim.advance(0.1)
    return out


def test_in_tracker_mode_the_planner_gets_the_trackers_tracks_of_a_walker_in_view() -> None:
    with SimBackend(placed_scenario((WALKER,)), perception=_tracker()) as sim:
        frames = _observe(sim, 20)
        truth = sim.truth().humans_W
    # Confirmed on the third scan; one id throughout; near the walker, not its exact position.
    assert [len(o.tracks) for o in frames] == [0, 0] + [1] * 18
    assert {o.tracks[0].track_id for o in frames[2:]} == {1}
    last = frames[-1].tracks[0]
    assert 0.0 < float(np.hypot(*(last.position_W - (truth[0] + 0.1 * np.array([1.0, 0.0])))))
    assert float(np.hypot(*(last.position_W - truth[0]))) < 0.3
    assert float(last.velocity_W[0]) < -0.7


def test_truth_mode_keeps_the_simulators_visible_humans() -> None:
    with SimBackend(placed_scenario((WALKER,))) as sim:
        obs = sim.observe()
        truth = sim.truth().humans_W
    assert len(obs.tracks) == 1 and np.array_equal(obs.tracks[0].position_W, truth[0])


def test_a_person_the_tracker_misses_in_plain_view_stays_an_obstacle() -> None:
    # Every detection dropped: no track, but the walker's returns are in the scan and the
    # planner's costmap marks them occupied (never free space).
    with SimBackend(placed_scenario((WALKER,)), perception=_tracker(miss_rate=1.0)) as sim:
        frames = _observe(sim, 5)
        truth = sim.truth().humans_W[0]
        ids, seen_W = sim.lidar_truth()
    obs = frames[-1]
    assert all(not o.tracks for o in frames)
    assert len(ids) == 1
    cost = build_costmap(obs, map_bounds(obs.grid), obs.grid.resolution_m, 0.3, 0.5)
    near = np.asarray(obs.laser_W)[np.hypot(*(np.asarray(obs.laser_W) - truth).T) < 0.3]
    assert len(near) >= 5
    row, col = cost.grid.world_to_cell(near)
    assert bool(cost.occupied[row, col].all())


def test_run_episode_in_tracker_mode_reports_its_perception_and_feeds_the_planner() -> None:
    seen: list[tuple[int, ...]] = []

    def hook(backend: SimBackend, planner: Planner, obs: Observation, plan: PlanResult, decision: object) -> None:
        seen.append(tuple(t.track_id for t in obs.tracks))

    result = run_episode(placed_scenario((WALKER,)), "peek", max_time_s=3.0, on_tick=hook, panic=False,
                         perception=PerceptionConfig(mode="tracker"))
    m = result.metrics
    assert m["perception"] == "tracker"
    assert (m["perception_miss_rate"], m["perception_false_positives"]) == (0.1, 0.05)
    assert (m["perception_position_noise_m"], m["perception_latency_s"]) == (0.05, 0.1)
    assert len(seen) == m["ticks"] == 30
    assert seen[:3] == [(), (), ()]  # three hits to confirm, a tick of latency
    assert {i for ids in seen for i in ids} == {1}


def test_peekpass_run_perception_tracker_on_a_short_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--scenario", "overtake", "--perception", "tracker", "--miss-rate", "0.2",
                 "--max-time", "2", "--json"])
    assert code == 0
    m = json.loads(capsys.readouterr().out)
    assert m["perception"] == "tracker" and m["perception_miss_rate"] == 0.2
    assert m["perception_latency_s"] == 0.1 and m["ticks"] == 20


def test_peekpass_run_without_perception_is_todays_truth_path(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "overtake", "--max-time", "1", "--json"]) == 0
    assert "perception" not in json.loads(capsys.readouterr().out)


def test_a_miss_rate_above_one_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "overtake", "--perception", "tracker", "--miss-rate", "1.5"]) == 2
    assert "miss_rate" in capsys.readouterr().err


def _seen_and_source_10m_ahead(perception: PerceptionConfig | None) -> tuple[bool, bool]:
    """Whether the cell 10 m ahead of the robot (empty hallway, in the front camera's clear
    view, beyond the lidar's 8 m) is seen, and whether it holds a fail-safe source."""
    with SimBackend(placed_scenario(()), perception=perception) as sim:
        obs = sim.observe()
    point = obs.robot.position_W + np.array([10.0, 0.75])
    row, col = obs.grid.world_to_cell(point[None, :])
    limits = FailsafeLimits.from_params(PlannerParams(), v_max_mps=obs.v_max_mps, robot_radius_m=obs.robot_radius_m)
    field = travel_time_field(obs, limits, centre_W=point)
    frow, fcol = field.grid.world_to_cell(point[None, :])
    return bool(obs.visible[row[0], col[0]]), bool(field.sources[frow[0], fcol[0]])


def test_on_the_tracker_path_space_beyond_the_lidar_is_unseen_and_a_failsafe_source() -> None:
    # The depth cameras see 12 m, the lidar 8 m; the tracker detects people with the lidar
    # only, so space 10 m ahead is not seen (and a body fits there: a fail-safe source),
    # while the truth path, whose people come from every sensor, sees it.
    assert _seen_and_source_10m_ahead(None) == (True, False)
    assert _seen_and_source_10m_ahead(_tracker()) == (False, True)


def test_on_the_tracker_path_space_within_the_lidars_range_stays_seen() -> None:
    with SimBackend(placed_scenario(()), perception=_tracker()) as sim:
        obs = sim.observe()
    row, col = obs.grid.world_to_cell(obs.robot.position_W[None, :] + np.array([[6.0, 0.75], [7.5, 0.0]]))
    assert obs.visible[row, col].tolist() == [True, True]
