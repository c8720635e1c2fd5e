"""What the fail-safe makes the peek family do (planner.failsafe, docs/PLANNER.md "Fail-safe").

The robot is driven kinematically (it follows each command exactly, as the
planner's own rollout says) through hand-built scenes whose visibility is ray
cast from the robot: a door on its side, a hallway whose view closes in. The
checks use the governor's entry point ``check_motion`` on the executed command
(one law for planner and governor) and, independently of the grid, the exact
travel time of a person from the room behind the door, who must cross the
door's opening.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from scipy import ndimage

from experiments import golden
from planner.config import PlannerParams
from planner.distilled.planner import make_distilled_planner
from planner.failsafe import FailsafeLimits, check_motion, first_step
from planner.peek_pass import PeekPassPlanner, make_nopeek_planner, make_peek_planner
from planner.primitives import V
from planner.state import Observation, PlanResult, RobotState
from planner.synthetic import door_observation
from tests.marks import first_fast

DOOR_X_M = 14.0
LIMITS = FailsafeLimits.from_params(PlannerParams(), v_max_mps=3.0, robot_radius_m=0.3)


def _door(robot: RobotState, time_s: float) -> Observation:
    return door_observation(robot, door_x_m=DOOR_X_M, time_s=time_s, range_m=10.0)


def _drive(planner: PeekPassPlanner, scene: Callable[[RobotState, float], Observation], start: RobotState,
           until_x_m: float, ticks: int = 80) -> list[tuple[Observation, PlanResult]]:
    """Plan and follow each command exactly (the planner's one-tick rollout) at 10 Hz."""
    planner.reset()
    out = []
    robot, t = start, 0.0
    for _ in range(ticks):
        obs = scene(robot, t)
        result = planner.plan(obs)
        out.append((obs, result))
        robot = RobotState(*first_step(robot, result.command, LIMITS.motion, 0.1).tolist())
        t = round(t + 0.1, 6)
        if robot.x_m > until_x_m:
            break
    return out


def _room_people_time_s(obs: Observation, points_W: np.ndarray) -> np.ndarray:
    """The earliest time a person hidden in the room can touch the robot at each point [s]:
    every path from the room crosses the door's hallway-side edge, so the shortest is at
    least ``min_q |s - q| + |q - p|`` over that edge (a point person; a body needs longer)."""
    g = obs.grid
    xs, ys = g.cell_centres()
    blocked = obs.visible | obs.static_occupied
    clearance = ndimage.distance_transform_edt(~blocked, sampling=g.resolution_m)
    in_room = (ys[:, None] > 1.75) & (np.abs(xs[None, :] - DOOR_X_M) < 3.0)
    rows, cols = np.nonzero(in_room & (clearance > LIMITS.human_radius_m - g.resolution_m))
    hidden = np.stack([xs[cols], ys[rows]], axis=1)
    if hidden.size == 0:
        return np.full(len(points_W), np.inf)
    edge = np.stack([np.linspace(DOOR_X_M - 0.5, DOOR_X_M + 0.5, 201), np.full(201, 1.5)], axis=1)
    to_edge = np.linalg.norm(hidden[:, None] - edge[None], axis=-1).min(axis=0)  # (Q,) nearest hidden person
    from_edge = np.linalg.norm(edge[None] - points_W[:, None], axis=-1)  # (P, Q)
    # Sampled every 5 mm along the edge: the minimum is found to within 5 mm.
    dist = (to_edge[None] + from_edge).min(axis=1) - 0.005
    return np.maximum(0.0, dist - LIMITS.contact_m) / LIMITS.speed_bound_mps


FAMILY = pytest.mark.parametrize("make", first_fast([make_peek_planner, make_distilled_planner], ids=["peek", "distilled"]))


@FAMILY
def test_beside_a_door_at_3_mps_the_robot_slows_so_it_can_stop_before_anyone_from_the_room_reaches_it(
    make: Callable[..., PeekPassPlanner],
) -> None:
    trace = _drive(make(), _door, RobotState(6.0, 0.6, 0.0, 3.0), until_x_m=16.0)
    assert trace[-1][0].robot.x_m > 15.0  # it got past the door
    speeds = np.array([obs.robot.v_mps for obs, _ in trace])
    xs = np.array([obs.robot.x_m for obs, _ in trace])
    assert speeds[xs < 8.0].min() >= 2.5  # (nearly) full speed while the door is far
    assert speeds[(xs > 11.0) & (xs < 14.0)].max() < 2.5  # slowed down approaching it
    for obs, result in trace:
        assert result.extras["failsafe_contingency"] == 0.0  # always an admissible candidate
        assert result.failsafe is not None and not result.failsafe.running_contingency
        # The governor's test of the very command agrees (one law).
        assert check_motion(obs, result.command, LIMITS).admissible
        # Independently of the grid: ahead of anyone from the room until at rest.
        path, t_s = result.failsafe.contingency_W, result.failsafe.contingency_t_s
        assert path.shape == (t_s.size, 2) and t_s[0] == 0.0
        assert np.all(_room_people_time_s(obs, path) > t_s)


def test_with_the_fail_safe_off_the_robot_passes_the_door_at_full_speed_where_it_could_not_stop() -> None:
    """failsafe=0 is the old planner: no test, no slowing at the door (and the governor's test
    refuses some of its commands there)."""
    trace = _drive(make_peek_planner(failsafe=0), _door, RobotState(6.0, 0.6, 0.0, 3.0), until_x_m=16.0)
    speeds = np.array([obs.robot.v_mps for obs, _ in trace])
    assert speeds.min() == pytest.approx(3.0)
    assert all(result.failsafe is None and "failsafe_v_bound_mps" not in result.extras for _, result in trace)
    refused = [not check_motion(obs, result.command, LIMITS).admissible for obs, result in trace]
    assert sum(refused) >= 3


def _closing_view(robot: RobotState, time_s: float) -> Observation:
    """A hallway seen fully for the first tick, then only up to 0.5 m ahead of the robot."""
    obs = door_observation(robot, door_x_m=40.0, time_s=time_s, range_m=10.0)
    if time_s < 0.05:
        return obs
    xs, _ = obs.grid.cell_centres()
    visible = obs.visible & (xs[None, :] < robot.x_m + 0.5)
    return dataclasses.replace(obs, visible=visible)


@pytest.mark.parametrize("make", [make_peek_planner, make_nopeek_planner, make_distilled_planner],
                         ids=["peek", "nopeek", "distilled"])
def test_when_no_candidate_is_admissible_the_stored_contingency_brings_the_robot_to_rest(
    make: Callable[..., PeekPassPlanner],
) -> None:
    trace = _drive(make(), _closing_view, RobotState(6.0, 0.0, 0.0, 3.0), until_x_m=30.0, ticks=25)
    first = trace[0][1]
    assert first.failsafe is not None and first.extras["failsafe_contingency"] == 0.0
    stored = first.failsafe
    v = np.array([obs.robot.v_mps for obs, _ in trace])
    rest = int(np.argmax(v < 1e-9))
    assert v[1] == pytest.approx(3.0) and rest > 1 and np.all(v[rest:] < 1e-9)
    # Until the robot is at rest nothing passes and the stored contingency runs; at rest,
    # standing is admissible (contact with a robot at rest is allowed) and it stays there.
    running = [result for _, result in trace[1:rest]]
    assert all(r.extras["failsafe_contingency"] == 1.0 and "stored contingency" in r.reason for r in running)
    assert not any("no feasible candidate" in r.reason for _, r in trace)
    # The commands are the stored contingency's: braking at the limit from the first tick's state.
    np.testing.assert_allclose(-np.diff(v[1 : rest + 1]), 0.2, atol=1e-9)
    stop_W = trace[-1][0].robot.position_W
    assert np.linalg.norm(stop_W - stored.contingency_W[-1]) < 0.05


def test_with_the_fail_safe_off_the_recorded_golden_ticks_come_out_as_recorded() -> None:
    """failsafe=0 restores the old behaviour: the golden open loop recorded before the fail-safe
    (kept in tests/golden/failsafe-off/, from the commit before the set was re-recorded for the
    shipped stack) is reproduced term for term and command for command."""
    before = golden.DEFAULT_DIR / "failsafe-off"
    observations = golden.load_observations(before)
    planner = PeekPassPlanner(PlannerParams(failsafe=0), name="peek")
    recorded = golden.load_open_loop(before)
    commands = np.zeros((len(observations), 2))
    rows = []
    for i, obs in enumerate(observations):
        result = planner.plan(obs)
        commands[i] = (result.command.v_mps, result.command.omega_radps)
        rows.append({k: np.asarray(v, dtype=float) for k, v in planner.last_terms.items()})
    width = recorded.commands.shape[0]
    assert width == len(observations)
    terms = {}
    for name in recorded.terms:
        grid = np.full(recorded.terms[name].shape, np.nan)
        for i, row in enumerate(rows):
            grid[i, : len(row[name])] = row[name]
        terms[name] = grid
    assert golden.compare_open_loop(recorded, golden.OpenLoop(terms=terms, commands=commands)) == []


def test_the_contingency_of_the_chosen_candidate_is_its_first_step_then_the_stop() -> None:
    obs = _door(RobotState(9.0, 0.6, 0.0, 2.5), 0.0)
    result = make_peek_planner().plan(obs)
    assert result.chosen is not None and result.failsafe is not None
    path = result.failsafe.contingency_W
    np.testing.assert_allclose(path[0], obs.robot.position_W)
    np.testing.assert_allclose(path[4], result.chosen.states[1, :2], atol=1e-12)  # the tick, 4 sub-steps
    verdict = check_motion(obs, result.command, LIMITS)
    np.testing.assert_allclose(verdict.contingency.states[:, :2], path, atol=1e-9)
    assert verdict.contingency.states[-1, V] == 0.0
    assert 0.0 < result.failsafe.v_bound_mps <= 3.0
    assert result.extras["failsafe_v_bound_mps"] == result.failsafe.v_bound_mps
    assert result.failsafe.travel_time_s.dtype == np.float32
    assert np.all(result.failsafe.travel_time_s <= result.failsafe.cap_s)
    assert result.failsafe.front_W.shape[1] == 2 and len(result.failsafe.front_W) > 0
