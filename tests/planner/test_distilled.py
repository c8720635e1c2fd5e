"""The ``distilled`` planner: registered by name, its choices, its features, and the guard's fallback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.distilled.planner import (
    DEFER_LABELS,
    DistilledPlanner,
    make_distilled_planner,
    plan_class,
)
from planner.distilled.policy import (
    CROP_COLS,
    CROP_ROWS,
    FEATURE_LAYOUT,
    FEATURE_SIZE,
    HUMAN_FEATURES,
    LABELS,
    NEAREST_HUMANS,
    PHASES,
    POSITION_SCALE_M,
    SPEED_SCALE_MPS,
    DistilledPolicy,
    GuardCaps,
    PolicyMemory,
    class_count,
    class_targets,
    feature_slice,
    features,
    stop_class,
)
from planner.peek_pass import make_peek_planner
from planner.primitives import Limits, build_library, rollout
from planner.registry import PLANNERS, PREDICTING_PLANNERS, available_planners, make_planner
from planner.state import Maneuver, RobotState
from planner.synthetic import Walker, hallway_observation

#: The guard's logic on single ticks with a walker just seen 1.6 m ahead of the robot at 2 m/s:
#: the fail-safe admits none of its candidates there (the walker is a source, and nothing stops
#: in time; ``test_the_guard_refuses_a_subtree_the_fail_safe_admits_nothing_of``), so these run
#: without it.
PARAMS = PlannerParams(failsafe=0)
#: Full speed, turn rate 0: the class of (top speed level, middle turn level).
FULL_AHEAD = (PARAMS.first_speed_levels - 1) * PARAMS.first_turn_levels + PARAMS.first_turn_levels // 2
LOOSE = GuardCaps(p_static=1.0, p_human=100.0, p_contact=100.0, rho=100.0)


def constant_policy(choice: int, caps: GuardCaps, label: Maneuver = Maneuver.CRUISE) -> DistilledPolicy:
    """A policy that picks ``choice`` (and labels ``label``) whatever it sees."""
    classes = class_count(PARAMS)
    action_b = np.full(classes, -10.0, dtype=np.float32)
    action_b[choice] = 10.0
    label_b = np.zeros(len(LABELS), dtype=np.float32)
    label_b[LABELS.index(label)] = 1.0
    return DistilledPolicy(
        layers=((np.zeros((FEATURE_SIZE, 2), np.float32), np.zeros(2, np.float32)),),
        action_head=(np.zeros((2, classes), np.float32), action_b),
        label_head=(np.zeros((2, len(LABELS)), np.float32), label_b),
        mean=np.zeros(FEATURE_SIZE, np.float32),
        scale=np.ones(FEATURE_SIZE, np.float32),
        caps=caps,
    )


def walker_ahead(gap_m: float = 1.6, time_s: float = 0.0):
    """The robot at 2 m/s on the hallway's right lane, a standing walker ``gap_m`` ahead of it."""
    return hallway_observation(RobotState(10.0, -0.75, 0.0, 2.0), (Walker(10.0 + gap_m, -0.75),), goal_x_m=45.0, time_s=time_s)


def test_distilled_is_registered_listed_and_takes_a_predictor() -> None:
    assert "distilled" in PLANNERS and "distilled" in available_planners()
    assert "distilled" in PREDICTING_PLANNERS
    planner = make_planner("distilled", c1=2.0)
    assert planner.name == "distilled" and planner.params.c1 == 2.0


def test_cli_lists_distilled_among_the_planners_of_run(capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    assert main(["run", "--scenario", "overtake", "--planner", "nope"]) != 0
    assert "distilled" in capsys.readouterr().err.split("valid planners:")[1]


def test_every_class_is_recovered_from_its_candidates_rollout() -> None:
    robot = RobotState(3.0, 0.2, 0.3, 1.2, 0.1)
    limits = Limits.from_params(PARAMS, 3.0)
    library = build_library(PARAMS, limits)
    states = rollout(library, robot, limits, PARAMS.horizon_steps)
    v_t, w_t = class_targets(PARAMS, 3.0)
    seen = set()
    for row in range(library.size):
        c = plan_class(PARAMS, 3.0, robot, states[row])
        assert np.isclose(v_t[c], library.v_targets[row, 0]) and np.isclose(w_t[c], library.omega_targets[row, 0])
        seen.add(c)
    assert seen == set(range(class_count(PARAMS)))
    assert plan_class(PARAMS, 3.0, robot, states[0]) == stop_class(PARAMS)  # candidate 0 is the full stop


def test_features_place_the_nearest_human_in_the_robot_frame() -> None:
    obs = hallway_observation(
        RobotState(10.0, -0.75, np.pi / 2, 1.0), (Walker(10.0, 0.25, 0.5, 0.0), Walker(20.0, -0.75)), goal_x_m=45.0
    )
    x = features(obs, PARAMS)
    assert x.shape == (FEATURE_SIZE,) and x.dtype == np.float32
    humans = x[feature_slice("humans")].reshape(NEAREST_HUMANS, HUMAN_FEATURES)
    # 1 m ahead of a robot facing +y, walking to its right (world +x is robot -y).
    assert np.allclose(humans[0, :5], [1.0 / POSITION_SCALE_M, 0.0, 0.0, -0.5 / 3.0, 1.0], atol=1e-6)
    assert humans[1, 4] == 1.0 and humans[2, 4] == 0.0  # two tracked, the rest padding


def test_feature_layout_adds_up_to_the_feature_vector() -> None:
    assert [name for name, _ in FEATURE_LAYOUT] == [
        "occupied", "unseen", "humans", "goal", "ego", "last_class", "last_label", "phase", "max_sep", "target"
    ]
    assert dict(FEATURE_LAYOUT)["occupied"] == CROP_ROWS * CROP_COLS == dict(FEATURE_LAYOUT)["unseen"]
    assert sum(size for _, size in FEATURE_LAYOUT) == FEATURE_SIZE == features(walker_ahead(), PARAMS).size
    assert feature_slice("target").stop == FEATURE_SIZE and feature_slice("occupied").start == 0


def test_features_carry_the_walkers_recent_motion() -> None:
    """The displacement over the track's history, in the robot frame (robot facing +y: world +x is robot -y)."""
    obs = hallway_observation(RobotState(10.0, -0.75, np.pi / 2, 1.0), (Walker(10.0, 0.25, 0.5, 0.0),), goal_x_m=45.0)
    (track,) = obs.tracks
    moved_W = np.asarray(track.position_W) - np.asarray(track.history_W)[0]
    assert np.linalg.norm(moved_W) > 0.0
    humans = features(obs, PARAMS)[feature_slice("humans")].reshape(NEAREST_HUMANS, HUMAN_FEATURES)
    assert np.allclose(humans[0, 5:7], [moved_W[1] / POSITION_SCALE_M, -moved_W[0] / POSITION_SCALE_M], atol=1e-6)


def test_memory_inputs_change_only_their_own_blocks() -> None:
    obs = walker_ahead()
    (track,) = obs.tracks
    blank = features(obs, PARAMS)
    assert not blank[feature_slice("last_class").start :].any()  # no memory: all memory blocks zero
    memory = PolicyMemory(last_class=FULL_AHEAD, last_label=Maneuver.PEEK, phase="peek", max_sep_m=1.0, target_id=track.track_id)
    x = features(obs, PARAMS, memory)
    assert np.array_equal(x[: feature_slice("last_class").start], blank[: feature_slice("last_class").start])
    assert np.allclose(x[feature_slice("last_class")], [1.0, 0.0, 1.0])  # top speed level, straight, present
    assert x[feature_slice("last_label")].tolist() == [float(lab == Maneuver.PEEK) for lab in LABELS]
    assert x[feature_slice("phase")].tolist() == [float(p == "peek") for p in PHASES]
    assert np.isclose(x[feature_slice("max_sep")][0], 1.0 / POSITION_SCALE_M)
    # The remembered human: 1.6 m ahead, standing, present.
    assert np.allclose(x[feature_slice("target")], [1.6 / POSITION_SCALE_M, 0.0, 0.0, 0.0, 1.0], atol=1e-6)
    # Another last class moves only the last-class block; hard left at speed 0 is (0, +1).
    other = features(obs, PARAMS, PolicyMemory(last_class=PARAMS.first_turn_levels - 1))
    assert np.allclose(other[feature_slice("last_class")], [0.0, 1.0, 1.0])
    assert np.array_equal(other[: feature_slice("last_class").start], blank[: feature_slice("last_class").start])
    # A remembered human that is no longer tracked reads as absent.
    assert not features(obs, PARAMS, PolicyMemory(target_id=track.track_id + 99))[feature_slice("target")].any()
    assert SPEED_SCALE_MPS > 0


def test_the_planner_remembers_the_executed_class_and_label_for_the_next_tick() -> None:
    obs = walker_ahead()
    planner = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE), PARAMS)
    assert planner.memory == PolicyMemory()
    accepted = planner.plan(obs)
    assert accepted.extras["distilled_fallback"] == 0.0
    assert planner.memory.last_class == FULL_AHEAD and planner.memory.last_label == accepted.maneuver
    assert planner.memory.target_id == obs.tracks[0].track_id  # the labeller's walker
    # On a fallback tick it is the class peek executed.
    caps = GuardCaps(p_static=1.0, p_human=100.0, p_contact=0.05, rho=100.0)
    refused_planner = DistilledPlanner(constant_policy(FULL_AHEAD, caps), PARAMS)
    refused = refused_planner.plan(obs)
    assert refused.extras["distilled_fallback"] == 1.0
    assert refused_planner.memory.last_class == plan_class(PARAMS, 3.0, obs.robot, refused.chosen.states)
    planner.reset()
    assert planner.memory == PolicyMemory()


def test_policy_round_trips_through_its_npz(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    policy = DistilledPolicy(
        layers=((rng.normal(size=(FEATURE_SIZE, 8)).astype(np.float32), rng.normal(size=8).astype(np.float32)),),
        action_head=(rng.normal(size=(8, 35)).astype(np.float32), rng.normal(size=35).astype(np.float32)),
        label_head=(rng.normal(size=(8, len(LABELS))).astype(np.float32), np.zeros(len(LABELS), np.float32)),
        mean=rng.normal(size=FEATURE_SIZE).astype(np.float32),
        scale=np.ones(FEATURE_SIZE, np.float32),
        caps=GuardCaps(0.1, 0.2, 0.3, 0.4),
    )
    policy.save(tmp_path / "p.npz")
    loaded = DistilledPolicy.load(tmp_path / "p.npz")
    x = features(walker_ahead(), PARAMS)
    for a, b in zip(policy.logits(x), loaded.logits(x), strict=True):
        assert np.array_equal(a, b)
    assert loaded.caps == policy.caps


def test_guard_falls_back_to_peek_when_the_choice_exceeds_the_contact_cap() -> None:
    obs = walker_ahead()
    caps = GuardCaps(p_static=1.0, p_human=100.0, p_contact=0.05, rho=100.0)
    planner = DistilledPlanner(constant_policy(FULL_AHEAD, caps), PARAMS)
    result = planner.plan(obs)
    expected = make_peek_planner(failsafe=0).plan(obs)
    assert result.extras["distilled_fallback"] == 1.0 and result.extras["distilled_class"] == FULL_AHEAD
    assert "p_contact" in result.reason
    assert result.command == expected.command
    assert planner.ticks == 1 and planner.fallbacks == 1


def test_guard_keeps_the_choice_under_loose_caps_and_executes_its_first_step() -> None:
    obs = walker_ahead()
    planner = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE), PARAMS)
    result = planner.plan(obs)
    assert result.extras["distilled_fallback"] == 0.0 and result.reason == ""
    assert plan_class(PARAMS, 3.0, obs.robot, result.chosen.states) == FULL_AHEAD
    # The same choice as peek's gives peek's command.
    peek = make_peek_planner(failsafe=0).plan(obs)
    agreeing = DistilledPlanner(constant_policy(plan_class(PARAMS, 3.0, obs.robot, peek.chosen.states), LOOSE), PARAMS)
    assert agreeing.plan(obs).command == peek.command


def test_fallback_rate_counts_ticks_since_reset() -> None:
    caps = GuardCaps(p_static=1.0, p_human=100.0, p_contact=0.05, rho=100.0)
    planner = DistilledPlanner(constant_policy(FULL_AHEAD, caps), PARAMS)
    far = hallway_observation(RobotState(10.0, -0.75, 0.0, 2.0), (), goal_x_m=45.0)
    rates = [planner.plan(o).extras["distilled_fallback_rate"] for o in (walker_ahead(), far, walker_ahead(time_s=0.1))]
    assert rates == [1.0, 0.5, 2.0 / 3.0]
    planner.reset()
    assert (planner.ticks, planner.fallbacks, planner.fallback_rate) == (0, 0, 0.0)


def test_unguarded_learner_executes_the_first_primitive_and_its_label() -> None:
    planner = DistilledPlanner(constant_policy(stop_class(PARAMS), LOOSE, Maneuver.FOLLOW), PARAMS, guard=False)
    result = planner.plan(walker_ahead())
    assert result.maneuver == Maneuver.FOLLOW and result.extras["distilled_fallback"] == 0.0
    assert result.command.v_mps < 2.0 and result.command.omega_radps == 0.0  # braking towards the stop


def test_shipped_weights_load() -> None:
    planner = make_distilled_planner()
    assert planner.policy.action_head[1].shape == (class_count(PARAMS),)


def test_a_deferred_label_hands_the_tick_to_peek_and_a_cruise_label_does_not() -> None:
    obs = walker_ahead()
    expected = make_peek_planner(failsafe=0).plan(obs)
    for label in DEFER_LABELS:
        result = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE, label), PARAMS).plan(obs)
        assert result.extras["distilled_fallback"] == 1.0 and "deferred" in result.reason
        assert result.command == expected.command
    kept = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE, Maneuver.CRUISE), PARAMS).plan(obs)
    assert kept.extras["distilled_fallback"] == 0.0


def test_a_speed_zero_choice_at_rest_is_a_stall_that_peek_decides() -> None:
    at_rest = hallway_observation(RobotState(10.0, -0.75, 0.0, 0.0), (), goal_x_m=45.0)
    result = DistilledPlanner(constant_policy(stop_class(PARAMS), LOOSE), PARAMS).plan(at_rest)
    assert result.extras["distilled_fallback"] == 1.0 and "stall" in result.reason
    assert result.command == make_peek_planner(failsafe=0).plan(at_rest).command
    assert result.command.v_mps > 0.0  # peek drives off towards the goal
    moving = hallway_observation(RobotState(10.0, -0.75, 0.0, 1.0), (), goal_x_m=45.0)
    braking = DistilledPlanner(constant_policy(stop_class(PARAMS), LOOSE), PARAMS).plan(moving)
    assert braking.extras["distilled_fallback"] == 0.0  # a stop while moving is a choice the caps judge


def test_a_speed_zero_choice_right_after_a_stall_stays_a_stall_until_the_policy_moves() -> None:
    """demo-oncoming seed 2: stop at rest (stall), peek moves off, the policy stops again: stop-and-go for 3 s."""
    planner = DistilledPlanner(constant_policy(stop_class(PARAMS), LOOSE), PARAMS)
    at_rest = hallway_observation(RobotState(10.0, -0.75, 0.0, 0.0), (), goal_x_m=45.0)
    creeping = hallway_observation(RobotState(10.0, -0.75, 0.0, 0.1), (), goal_x_m=45.0, time_s=0.1)
    first, second = planner.plan(at_rest), planner.plan(creeping)
    assert "stall (a speed-0 primitive with the robot at rest)" in first.reason
    assert second.extras["distilled_fallback"] == 1.0 and "right after a stall" in second.reason
    assert second.command == make_peek_planner(failsafe=0).plan(creeping).command
    assert (planner.ticks, planner.fallbacks) == (2, 2)
    # A moving choice clears the latch: the next speed-0 choice at speed is the caps' again.
    planner.policy = constant_policy(FULL_AHEAD, LOOSE)
    assert planner.plan(creeping).extras["distilled_fallback"] == 0.0
    planner.policy = constant_policy(stop_class(PARAMS), LOOSE)
    assert planner.plan(creeping).extras["distilled_fallback"] == 0.0


def test_a_robot_facing_away_from_the_goal_is_peeks_to_turn() -> None:
    """demo-oncoming seed 1: after peek's retreat the policy drove away from the goal at full speed, within every cap."""
    away = hallway_observation(RobotState(10.0, -0.75, np.pi, 1.0), (), goal_x_m=45.0)
    result = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE), PARAMS).plan(away)
    assert result.extras["distilled_fallback"] == 1.0 and "wrong way" in result.reason
    assert result.command == make_peek_planner(failsafe=0).plan(away).command
    ahead = hallway_observation(RobotState(10.0, -0.75, 0.3, 1.0), (), goal_x_m=45.0)
    assert DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE), PARAMS).plan(ahead).extras["distilled_fallback"] == 0.0


def test_the_guard_refuses_a_subtree_the_fail_safe_admits_nothing_of() -> None:
    """With the fail-safe on, a continuation must be admissible too: none is at 2 m/s 1.6 m behind
    a walker just seen, so the guard hands the tick to peek, which runs its contingency."""
    obs = walker_ahead()
    planner = DistilledPlanner(constant_policy(FULL_AHEAD, LOOSE), PlannerParams())
    result = planner.plan(obs)
    assert result.extras["distilled_fallback"] == 1.0
    assert "fail-safe (no continuation is admissible)" in result.reason
    assert result.extras["failsafe_contingency"] == 1.0 and result.command.v_mps < 2.0
