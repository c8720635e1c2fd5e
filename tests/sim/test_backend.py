"""SimBackend: the observation contract, tracks and histories, goals, resets, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.state import Command, Observation, RobotState
from sim.backend import HISTORY_DT_S, SimBackend
from sim.scenarios import HumanSpec, ScenarioError
from sim.sensors import SensorParams
from tests.scenes import placed_scenario


def _drive(sim: SimBackend, seconds: float, command: Command = Command(0.0, 0.0), dt: float = 0.1) -> Observation:
    obs = sim.observe()
    for _ in range(int(round(seconds / dt))):
        sim.send(command)
        sim.advance(dt)
        obs = sim.observe()
    return obs


def test_observation_holds_one_grid_for_map_and_visibility() -> None:
    with SimBackend("hallway-50", seed=0) as sim:
        obs = sim.observe()
    assert obs.static_occupied.shape == obs.visible.shape == (obs.grid.rows, obs.grid.cols)
    assert obs.grid.resolution_m == 0.05
    assert obs.grid.cols * obs.grid.resolution_m == pytest.approx(50.0)
    assert obs.visible.dtype == bool and not obs.visible.flags.writeable
    assert obs.laser_W.ndim == 2 and obs.laser_W.shape[1] == 2 and len(obs.laser_W) > 100
    assert obs.robot_radius_m == pytest.approx(0.3)


def test_tracks_are_only_the_seen_humans_with_a_growing_history(walker: HumanSpec) -> None:
    hidden = HumanSpec(x_m=7.0, y_m=-0.75, direction=1, speed_mps=1.0, lane_y_m=-0.75)
    sim = SimBackend(placed_scenario((walker, hidden)))
    obs = sim.observe()
    assert [t.track_id for t in obs.tracks] == [0]
    assert obs.tracks[0].history_W.shape == (1, 2)
    obs = _drive(sim, 1.0)
    track = obs.tracks[0]
    assert track.history_W.shape == (11, 2)
    assert track.history_dt_s == HISTORY_DT_S
    assert np.allclose(track.history_W[-1], track.position_W)
    steps = np.diff(track.history_W, axis=0)
    assert np.allclose(steps[:, 0], 1.0 * HISTORY_DT_S, atol=0.02)
    obs = _drive(sim, 4.0)
    assert obs.tracks[0].history_W.shape == (33, 2)  # 3.2 s at 0.1 s


def test_a_human_seen_only_recently_has_a_short_history(walker: HumanSpec) -> None:
    # The second walker is hidden behind the first until the robot moves aside.
    hidden = HumanSpec(x_m=8.0, y_m=-0.75, direction=1, speed_mps=1.0, lane_y_m=-0.75)
    sim = SimBackend(placed_scenario((walker, hidden), robot_start=(2.0, -0.75, 0.0)))
    _drive(sim, 2.0)
    assert 1 not in {t.track_id for t in sim.observe().tracks}
    sim.set_robot_state(RobotState(5.0, 0.9, 0.0))
    obs = _drive(sim, 0.5)
    tracks = {t.track_id: t for t in obs.tracks}
    assert 1 in tracks
    assert len(tracks[1].history_W) <= 6
    assert len(tracks[0].history_W) > len(tracks[1].history_W)


def test_commands_move_the_robot_within_its_limits() -> None:
    sim = SimBackend("overtake")
    _drive(sim, 1.0, Command(10.0, 5.0))
    s = sim.robot_state
    assert 0 < s.v_mps <= 2.0 + 1e-9  # 2 m/s^2 for 1 s
    assert abs(s.omega_radps) <= 2.0 + 1e-9
    sim.send(Command(float("nan"), 0.0))
    sim.advance(0.5)
    assert sim.robot_state.v_mps < s.v_mps


def test_set_goal_and_set_robot_state_drive_the_episode(walker: HumanSpec) -> None:
    sim = SimBackend(placed_scenario((walker,)))
    sim.set_goal((3.0, 1.0))
    goal = sim.observe().goal_W
    assert goal is not None and np.allclose(goal, (3.0, 1.0))
    sim.set_robot_state(RobotState(3.1, 0.9, 0.0))
    sim.advance(0.1)
    assert sim.done and sim.outcome == "success"
    assert sim.metrics()["success"] is True


def test_driving_into_a_standing_human_is_a_collision() -> None:
    standing = HumanSpec(x_m=4.0, y_m=-0.75, direction=1, speed_mps=0.0, lane_y_m=-0.75)
    sim = SimBackend(placed_scenario((standing,)))
    _drive(sim, 4.0, Command(1.5, 0.0))
    m = sim.metrics()
    assert sim.outcome == "collision" and m["collisions_human"] == 1 and m["success"] is False


def test_the_walls_stop_the_robot_and_count_once() -> None:
    sim = SimBackend(placed_scenario((), robot_start=(2.0, 0.0, np.pi / 2)), stop_on_collision=False)
    _drive(sim, 3.0, Command(1.0, 0.0))
    assert sim.robot_state.y_m <= 1.5 - 0.3 + 1e-9
    assert sim.metrics()["collisions_wall"] == 1


def test_reset_starts_over_and_keeps_overrides() -> None:
    sim = SimBackend("hallway-25", seed=4, human_speed=0.5)
    first = sim.humans_W.copy()
    _drive(sim, 2.0, Command(1.0, 0.0))
    sim.reset()
    assert sim.time_s == 0.0 and not sim.done
    assert np.allclose(sim.humans_W, first)
    assert sim.scenario.human_speed_mps == 0.5
    sim.reset(scenario="overtake", seed=1)
    assert sim.scenario_name == "overtake" and len(sim.humans_W) == 1


def test_same_seed_same_world_different_seed_different_world() -> None:
    a, b, c = (SimBackend("hallway-50", seed=s) for s in (7, 7, 8))
    for sim in (a, b, c):
        _drive(sim, 3.0, Command(1.0, 0.0))
    assert np.array_equal(a.humans_W, b.humans_W)
    assert a.metrics() == b.metrics()
    assert a.humans_W.shape != c.humans_W.shape or not np.allclose(a.humans_W, c.humans_W)


def test_track_noise_is_optional_bounded_and_seeded(walker: HumanSpec) -> None:
    def first_track(seed: int, noise: float) -> np.ndarray:
        sc = dataclasses.replace(placed_scenario((walker,)), seed=seed)
        sim = SimBackend(sc, sensor_params=SensorParams(track_noise_std_m=noise))
        obs = _drive(sim, 1.0)
        return np.array(obs.tracks[0].history_W)

    clean = first_track(0, 0.0)
    noisy = first_track(0, 0.05)
    assert not np.allclose(clean, noisy)
    assert np.abs(clean - noisy).max() < 0.3
    assert np.array_equal(noisy, first_track(0, 0.05))


def test_a_failed_reset_leaves_the_episode_untouched() -> None:
    sim = SimBackend("hallway-25", seed=1)
    _drive(sim, 1.0, Command(1.0, 0.0))
    t, humans = sim.time_s, sim.humans_W.copy()
    with pytest.raises(ScenarioError, match="human_speed"):
        sim.reset(human_speed=-1.0)
    with pytest.raises(ScenarioError, match="density"):
        sim.reset(density=20.0, width_m=1.0)
    assert sim.time_s == t and np.array_equal(sim.humans_W, humans)
    sim.reset()
    assert sim.scenario.human_speed_mps == 1.0 and sim.hallway_width_m == 3.0


def test_reset_restarts_a_hand_made_scenario(walker: HumanSpec) -> None:
    sim = SimBackend(placed_scenario((walker,), length_m=15.0))
    _drive(sim, 1.0, Command(1.0, 0.0))
    sim.reset()
    assert sim.hallway_length_m == 15.0 and len(sim.humans_W) == 1 and sim.time_s == 0.0
    sim.reset(seed=9)
    assert sim.seed == 9 and sim.hallway_length_m == 15.0


def test_a_standing_robot_in_a_busy_hallway_is_walked_around_not_into() -> None:
    sim = SimBackend("hallway-50", seed=2, density=6.0, stuck_window_s=None)  # standing still on purpose
    _drive(sim, 25.0, Command(0.0, 0.0))
    m = sim.metrics()
    assert sim.outcome is None and m["collisions_human"] == 0
    assert m["human_path_changes"] >= 1


def test_a_far_end_goal_is_reached_on_the_finish_line_before_it() -> None:
    from sim.scenarios import FINISH_BEFORE_GOAL_M

    sim = SimBackend("hallway-25", seed=0, density=0.0, human_speed=0.0)
    goal = sim.observe().goal_W
    assert goal is not None and goal[0] == pytest.approx(24.0)  # the planner is sent to the end
    finish = goal[0] - FINISH_BEFORE_GOAL_M
    sim.set_robot_state(RobotState(finish - 0.05, -0.75, 0.0))
    sim.advance(0.05)
    assert not sim.done
    sim.set_robot_state(RobotState(finish + 0.01, -0.75, 0.0, v_mps=2.0))
    sim.advance(0.05)
    assert sim.done and sim.outcome == "success"


@pytest.mark.parametrize("kernels", ["numpy", "numba"])
def test_a_walker_speed_limit_keeps_every_walker_within_it_and_none_changes_nothing(kernels: str) -> None:
    """R6's crossing scene at 1.5 m/s: its walkers' own cap (1.3x) lets them past 1.5 m/s;
    the limit holds every one at or under it, in both kernels."""
    from planner.fast import base as kernels_base
    from sim.scenarios import make_scenario

    if kernels == "numba" and kernels_base.numba is None:
        pytest.skip("numba is not installed")

    scene = make_scenario("crossing", seed=3, human_speed=1.5)

    def fastest(scenario: object, seconds: float = 12.0) -> tuple[float, np.ndarray]:
        with kernels_base.backend(kernels):
            sim = SimBackend(scenario)  # type: ignore[arg-type]
        top = 0.0
        for _ in range(int(seconds / 0.1)):
            sim.send(Command(0.0, 0.0))
            sim.advance(0.1)
            v = sim.human_velocities_W
            if len(v):
                top = max(top, float(np.hypot(v[:, 0], v[:, 1]).max()))
        return top, sim.humans_W

    free, free_end = fastest(scene)
    limited, _ = fastest(dataclasses.replace(scene, walker_speed_limit_mps=1.5))
    assert free > 1.5 + 1e-6  # the scene's walkers do exceed the bound on their own
    assert limited <= 1.5 + 1e-9
    again, again_end = fastest(dataclasses.replace(scene, walker_speed_limit_mps=None))
    assert again == free and np.array_equal(again_end, free_end)
