"""``panic_dodges``: a dodge from a walker closing from behind counts as panic only when it was needless."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from experiments.episode import EpisodeResult, run_episode
from experiments.panic import PanicMeter
from planner.peek_pass import make_peek_planner
from planner.registry import make_planner
from planner.route_frame import rear_tracks
from sim.backend import SimBackend
from sim.scenarios import HumanSpec, Scenario, make_scenario

#: Keys that exist only while the meter runs.
PANIC_KEYS = ("panic_dodges", "dodge_episodes")


def rear_runner(speed_mps: float = 3.0, max_time_s: float = 4.0) -> Scenario:
    """An empty 50 m hallway, the 1 m/s robot at x = 6 m, one walker 4 m behind it in its lane."""
    base = make_scenario("hallway-50", seed=0, density=0.0)
    walker = HumanSpec(2.0, -0.75, 1, speed_mps, -0.75)
    return dataclasses.replace(
        base, placed=(walker,), crowd_humans=0, max_time_s=max_time_s, robot_start=(6.0, -0.75, 0.0), profile="hardware"
    )


@pytest.fixture(scope="module")
def runner_episode() -> EpisodeResult:
    return run_episode(rear_runner(), "peek")


def test_needless_dodge_from_a_rear_runner_is_panic(runner_episode: EpisodeResult) -> None:
    m = runner_episode.metrics
    # Nothing would have touched a robot that drove on, yet it swerved: left, into the lane the
    # walker takes to overtake, and the walker runs into it (a 4 cm overlap at t = 1.6 s, which
    # the crowd's projection pushes apart: counted since the contact rule reads the gaps before
    # that projection; before that fix this episode showed no contact).
    assert m["collisions_human"] == 1
    assert m["dodge_episodes"] >= 1
    assert 1 <= m["panic_dodges"] <= m["dodge_episodes"]
    assert np.max(np.abs(runner_episode.trajectory[:, 1] + 0.75)) > 0.3


def _run_with_meter(scenario: Scenario, ignore_robot: bool) -> tuple[PanicMeter, SimBackend]:
    backend = SimBackend(scenario)
    if ignore_robot:
        # A walker who neither sees the robot nor overtakes it: it keeps its lane at full speed.
        backend.crowd.params = dataclasses.replace(
            backend.crowd.params, robot_by_sight=True, sight_range_m=0.0, overtake_lookahead_m=0.0
        )
        backend.crowd.aware[:] = False
    planner = make_planner("peek")
    planner.reset()
    meter = PanicMeter(0.1)
    with backend:
        while not backend.done:
            obs = backend.observe()
            command = planner.plan(obs).command
            meter.tick(backend, planner, obs, command)
            backend.send(command)
            backend.advance(0.1)
    return meter, backend


def test_dodge_from_a_walker_that_would_hit_is_not_panic() -> None:
    meter, backend = _run_with_meter(rear_runner(), ignore_robot=True)
    assert meter.dodges >= 1
    assert meter.panic_dodges == 0
    # Same walker, same speed, but yielding as usual: the same meter calls that dodge panic.
    yielding, _ = _run_with_meter(rear_runner(), ignore_robot=False)
    assert yielding.panic_dodges >= 1


def test_the_meter_does_not_perturb_the_episode(runner_episode: EpisodeResult) -> None:
    off = run_episode(rear_runner(), "peek", panic=False)
    assert off.metrics["panic_dodges"] is None and off.metrics["dodge_episodes"] is None
    assert runner_episode.metrics["panic_dodges"] >= 1  # the meter did re-plan and fork
    np.testing.assert_array_equal(runner_episode.trajectory, off.trajectory)
    assert runner_episode.maneuvers == off.maneuvers
    on_m = {k: v for k, v in runner_episode.deterministic_metrics.items() if k not in PANIC_KEYS}
    off_m = {k: v for k, v in off.deterministic_metrics.items() if k not in PANIC_KEYS}
    assert on_m == off_m


@pytest.mark.parametrize("name", ["follow", "cadrl", "psmm", "hateb"])
def test_baselines_without_predictions_report_none(name: str) -> None:
    m = run_episode(rear_runner(max_time_s=0.5), name).metrics
    assert m["panic_dodges"] is None and m["dodge_episodes"] is None


def test_drop_rear_samples_drops_only_tracks_behind_the_robot() -> None:
    backend = SimBackend(
        dataclasses.replace(
            rear_runner(),
            placed=(HumanSpec(4.5, -0.75, 1, 1.0, -0.75), HumanSpec(9.0, -0.75, 1, 1.0, -0.75)),
        )
    )
    obs = backend.observe()
    assert len(obs.tracks) == 2
    assert rear_tracks(obs).tolist() == [obs.tracks[0].position_W[0] < 6.0, obs.tracks[1].position_W[0] < 6.0]
    planner = make_peek_planner()
    full = planner.build_context(obs)
    planner.drop_rear_samples = True
    front = planner.build_context(obs)
    assert full.samples_W.shape[0] == 2 and front.samples_W.shape[0] == 1
    assert [t.track_id for t in front.tracks] == [t.track_id for t in obs.tracks if t.position_W[0] > 6.0]
    np.testing.assert_array_equal(front.samples_W[0], full.samples_W[[t.position_W[0] > 6.0 for t in obs.tracks]][0])


def test_sweep_rows_carry_the_key_in_both_envs() -> None:
    from experiments.sweeps.config import EpisodeConfig
    from experiments.sweeps.runner import run_one

    peekpass = run_one(EpisodeConfig("hallway-25", "follow", 0, max_time_s=0.5).to_dict())
    assert "panic_dodges" in peekpass["metrics"] and peekpass["metrics"]["panic_dodges"] is None
    pytest.importorskip("highway_env")
    highway = run_one(EpisodeConfig("laned", "peek", 0, max_time_s=0.5, env="highway").to_dict())
    assert highway["metrics"]["panic_dodges"] is None and highway["metrics"]["dodge_episodes"] is None


@pytest.mark.parametrize(
    ("robot_v_mps", "human_v_mps", "caused"),
    [(1.0, 0.0, True), (0.0, 2.0, False), (1.0, 2.5, False), (1.0, -0.5, True)],
)
def test_a_personal_space_entry_is_robot_caused_when_the_robot_closes_in_faster(
    robot_v_mps: float, human_v_mps: float, caused: bool
) -> None:
    from experiments.panic import _ids_in_personal_space
    from planner.state import RobotState

    # The human stands 0.9 m behind the robot's centre (gap 0.35 m, inside the 0.5 m bubble),
    # the robot faces -x so positive v drives it towards them; the human walks +x.
    backend = SimBackend(dataclasses.replace(rear_runner(), placed=(HumanSpec(5.1, -0.75, 1, 1.0, -0.75),)))
    backend.set_robot_state(RobotState(6.0, -0.75, np.pi, robot_v_mps, 0.0))
    backend.crowd.velocities_W[0] = (human_v_mps, 0.0)
    ids, robot_caused = _ids_in_personal_space(backend)
    assert ids == [int(backend.human_ids[0])]
    assert robot_caused == [caused]
