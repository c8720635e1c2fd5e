"""The governor's visibility speed cap: stop short of unseen free space along the commanded path."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.runtime import Runtime
from app.safety import Decision, SafetyGovernor, SafetyLimits, Source
from app.visibility_cap import stopping_distance_m, stopping_speed_mps
from planner.state import Command, GridSpec, HumanTrack, Observation, RobotState
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend

RES_M = 0.1
RADIUS_M = 0.3
REACTION_S = 0.2
MARGIN_M = 0.3
ACCEL_MPS2 = 3.0
#: one corridor sample: the measured distance is exact to within this [m]
STEP_M = 0.5 * RES_M


def limits(**overrides: float | bool) -> SafetyLimits:
    base: dict[str, float | bool] = {"visibility_reaction_s": REACTION_S, "visibility_margin_m": MARGIN_M,
                                     "accel_max_mps2": ACCEL_MPS2}
    return SafetyLimits(**{**base, **overrides})  # type: ignore[arg-type]


class World:
    """A 20 m x 3 m hallway on a 0.1 m grid (walls two cells thick), all of it seen."""

    def __init__(self, length_m: float = 20.0) -> None:
        self.grid = GridSpec(0.0, -1.7, RES_M, 34, int(length_m / RES_M))
        self.occupied = np.zeros((self.grid.rows, self.grid.cols), dtype=bool)
        self.occupied[:2, :] = True
        self.occupied[-2:, :] = True
        self.visible = np.ones_like(self.occupied)
        self.xs, self.ys = self.grid.cell_centres()

    def hide_x(self, lo_m: float, hi_m: float = math.inf) -> World:
        """Cells with centre x in ``[lo_m, hi_m)`` are not seen."""
        self.visible[:, (self.xs >= lo_m) & (self.xs < hi_m)] = False
        return self

    def obs(self, robot: RobotState, tracks: tuple[HumanTrack, ...] = ()) -> Observation:
        return Observation(time_s=0.0, robot=robot, goal_W=None, tracks=tracks, grid=self.grid,
                           static_occupied=self.occupied, visible=self.visible.copy(),
                           robot_radius_m=RADIUS_M)


def decide(world: World, robot: RobotState, command: Command, *, teleop: bool = False,
           tracks: tuple[HumanTrack, ...] = (), **lim: float | bool) -> Decision:
    """One tick of a fresh governor (no ramp yet) with ``command`` from the planner or teleop."""
    governor = SafetyGovernor(limits(**lim))
    if teleop:
        governor.teleop(command, 0.0)
    else:
        governor.planner_command(command, 0.0)
    return governor.govern(0.0, robot, tracks, RADIUS_M, obs=world.obs(robot, tracks))


def expected_speed(distance_m: float) -> float:
    return stopping_speed_mps(distance_m, REACTION_S, ACCEL_MPS2, MARGIN_M)


def test_stopping_speed_inverts_stopping_distance() -> None:
    for v in (0.1, 0.7, 1.5, 3.0):
        d = stopping_distance_m(v, REACTION_S, ACCEL_MPS2, MARGIN_M)
        assert stopping_speed_mps(d, REACTION_S, ACCEL_MPS2, MARGIN_M) == pytest.approx(v)
    assert stopping_speed_mps(MARGIN_M, REACTION_S, ACCEL_MPS2, MARGIN_M) == 0.0
    assert stopping_speed_mps(math.inf, REACTION_S, ACCEL_MPS2, MARGIN_M) == math.inf


def test_unseen_free_space_one_metre_ahead_binds_at_the_stopping_speed() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    front_m = robot.x_m + RADIUS_M
    world = World().hide_x(front_m + 1.0)  # unseen from 1 m in front of the body on
    decision = decide(world, robot, Command(3.0, 0.0))
    assert 1.0 - STEP_M - 1e-9 <= decision.unseen_ahead_m <= 1.0 + 1e-9, "never farther than the truth"
    v = decision.command.v_mps
    assert expected_speed(1.0 - STEP_M) - 1e-9 <= v <= expected_speed(1.0) + 1e-9
    assert v == pytest.approx(expected_speed(decision.unseen_ahead_m))
    assert 1.3 < v < 1.6  # 0.2 s reaction, 3 m/s^2, 0.3 m margin: about 1.5 m/s
    assert decision.command.omega_radps == 0.0
    (reason,) = [r for r in decision.reasons if r.startswith("visibility cap")]
    assert re.fullmatch(r"visibility cap \d+\.\d\d m/s \(unseen space \d+\.\d\d m ahead\)", reason)
    assert f"{v:.2f} m/s" in reason and f"{decision.unseen_ahead_m:.2f} m ahead" in reason


def test_a_slower_command_within_the_bound_is_left_alone() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    world = World().hide_x(robot.x_m + RADIUS_M + 1.0)
    decision = decide(world, robot, Command(1.0, 0.0))
    assert decision.command == Command(1.0, 0.0)
    assert not decision.reasons


def test_all_free_space_visible_does_not_bind() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    decision = decide(World(), robot, Command(3.0, 0.0))
    assert decision.command == Command(3.0, 0.0)
    assert decision.reasons == ()
    assert decision.unseen_ahead_m == math.inf and decision.v_visibility_mps == math.inf


def test_unseen_space_behind_the_robot_binds_only_when_reversing() -> None:
    robot = RobotState(5.0, 0.05, 0.0)
    world = World().hide_x(0.0, robot.x_m - RADIUS_M - 0.6)  # 0.6 m behind the body
    forward = decide(world, robot, Command(2.0, 0.0))
    backward = decide(world, robot, Command(-2.0, 0.0))
    assert forward.command == Command(2.0, 0.0)
    assert backward.command.v_mps == pytest.approx(-expected_speed(backward.unseen_ahead_m))
    assert 0.6 - STEP_M - 1e-9 <= backward.unseen_ahead_m <= 0.6 + 1e-9


def test_the_corridor_follows_the_commanded_arc() -> None:
    """Unseen space off to the left binds a left turn, not a straight run or a right turn."""
    robot = RobotState(5.0, 0.05, 0.0)
    world = World()
    world.visible[np.ix_(world.ys > 0.5, (world.xs > 5.6) & (world.xs < 7.5))] = False
    straight = decide(world, robot, Command(2.0, 0.0))
    right = decide(world, robot, Command(2.0, -1.0))
    left = decide(world, robot, Command(2.0, 1.0))
    assert straight.command == Command(2.0, 0.0) and right.command == Command(2.0, -1.0)
    assert left.command.v_mps < 2.0 and left.command.omega_radps == 1.0
    assert any(r.startswith("visibility cap") for r in left.reasons)


def test_a_seen_humans_body_is_not_unseen_space_but_its_shadow_is() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    human = HumanTrack(1, np.array([4.0, 0.05]), np.zeros(2), np.array([[4.0, 0.05]]), 0.1, 0.25)
    world = World()
    # the sensors see neither the body nor the shadow behind it
    gx, gy = np.meshgrid(world.xs, world.ys)
    body = np.hypot(gx - 4.0, gy - 0.05) <= 0.3
    shadow = (gx > 4.0) & (np.abs(gy - 0.05) < 0.4)
    world.visible[body | shadow] = False
    decision = decide(world, robot, Command(3.0, 0.0), tracks=(human,), separation_gain_per_s=5.0)
    # the unseen space starts behind the body (x > 4.25), not at its front (x = 3.7)
    assert decision.unseen_ahead_m > 4.25 - robot.x_m - RADIUS_M
    assert decision.unseen_ahead_m <= 4.4 - robot.x_m - RADIUS_M


def _with_room(world: World, door: bool) -> World:
    rows = 48  # y from -1.7 to 3.1
    grid = GridSpec(0.0, -1.7, RES_M, rows, world.grid.cols)
    occupied = np.zeros((rows, grid.cols), dtype=bool)
    occupied[:2, :] = True  # right wall, y < -1.5
    occupied[32, :] = True  # the hallway's thin left wall, y in [1.5, 1.6)
    occupied[-2:, :] = True  # the room's far wall
    occupied[32:, :5] = True  # the room's end walls
    occupied[32:, -5:] = True
    if door:
        occupied[32, 150:160] = False  # a 1 m door at x = 15..16 m
    world.grid, world.occupied = grid, occupied
    world.xs, world.ys = grid.cell_centres()
    world.visible = np.ones_like(occupied)
    world.visible[33:-2, :] = False  # the room is not seen
    return world


@pytest.mark.parametrize("door", [False, True])
def test_unseen_room_behind_a_wall_does_not_bind_a_robot_beside_it(door: bool) -> None:
    robot = RobotState(5.0, 1.1, 0.0)  # body edge at y = 1.4, the wall at 1.5
    decision = decide(_with_room(World(), door), robot, Command(3.0, 0.0))
    assert decision.command == Command(3.0, 0.0)
    left = decide(_with_room(World(), door), robot, Command(3.0, 2.0))  # turning into the wall
    assert left.command == Command(3.0, 2.0), "space behind a wall on the path is not on the path"


def test_a_closed_room_is_not_free_space_even_where_the_body_overlaps_its_wall() -> None:
    """Localisation puts the body across the thin wall: only a room with a door counts."""
    robot = RobotState(5.0, 1.35, 0.0)  # body edge at y = 1.65, inside the room's first row
    closed = decide(_with_room(World(), door=False), robot, Command(3.0, 0.0))
    open_ = decide(_with_room(World(), door=True), robot, Command(3.0, 0.0))
    assert closed.command == Command(3.0, 0.0) and closed.reasons == ()
    assert open_.command.v_mps < 3.0 and open_.unseen_ahead_m < 0.1
    assert any(r.startswith("visibility cap") for r in open_.reasons)


def test_teleop_is_capped_too() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    world = World().hide_x(robot.x_m + RADIUS_M + 0.5)
    decision = decide(world, robot, Command(1.5, 0.3), teleop=True)
    assert decision.source is Source.TELEOP
    assert decision.command.v_mps == pytest.approx(expected_speed(decision.unseen_ahead_m))
    assert decision.command.v_mps < 0.8 and decision.command.omega_radps == 0.3
    assert any(r.startswith("visibility cap") for r in decision.reasons)


def test_the_cap_switched_off_or_without_an_observation_does_nothing() -> None:
    robot = RobotState(2.0, 0.05, 0.0)
    world = World().hide_x(robot.x_m + RADIUS_M + 0.5)
    off = decide(world, robot, Command(3.0, 0.0), visibility_cap=False)
    assert off.command == Command(3.0, 0.0)
    governor = SafetyGovernor(limits())
    governor.planner_command(Command(3.0, 0.0), 0.0)
    assert governor.govern(0.0, robot, (), RADIUS_M).command == Command(3.0, 0.0)


def test_the_cap_never_raises_a_command() -> None:
    """Against the same governor without the cap, over random commands, poses and blind spots."""
    rng = np.random.default_rng(16)
    capped_count = 0
    for _ in range(200):
        world = World()
        robot = RobotState(rng.uniform(1.0, 19.0), rng.uniform(-1.0, 1.0), rng.uniform(-math.pi, math.pi))
        lo = robot.x_m + rng.uniform(-3.0, 3.0)
        world.visible[:, (world.xs >= lo) & (world.xs < lo + rng.uniform(0.2, 5.0))] = False
        command = Command(float(rng.choice([0.0, rng.uniform(-3.0, 3.0)])), rng.uniform(-2.5, 2.5))
        with_cap = decide(world, robot, command)
        without = decide(world, robot, command, visibility_cap=False)
        assert abs(with_cap.command.v_mps) <= abs(without.command.v_mps)
        assert with_cap.command.v_mps * without.command.v_mps >= 0.0
        assert with_cap.command.omega_radps == without.command.omega_radps
        capped_count += with_cap.command != without.command
    assert 20 < capped_count < 180, "the random cases must exercise both outcomes"


class ShortSightBackend(HallwayBackend):
    """The fake hallway, but the sensors see only ``sight_m`` around the robot."""

    def __init__(self, sight_m: float) -> None:
        super().__init__(human_x_m=30.0)
        self.sight_m = sight_m

    def _observe(self) -> Observation:
        obs = super()._observe()
        xs, _ = self.grid.cell_centres()
        near = np.abs(xs - self.robot.x_m) < self.sight_m
        visible = np.broadcast_to(near, (self.grid.rows, self.grid.cols)).copy()
        return Observation(time_s=obs.time_s, robot=obs.robot, goal_W=obs.goal_W, tracks=obs.tracks,
                           grid=obs.grid, static_occupied=obs.static_occupied, visible=visible)


@pytest.mark.parametrize("cap", [True, False])
def test_the_runtime_shows_the_cap_in_api_state(cap: bool, tmp_path: Path) -> None:
    settings = fast_settings(data_dir=tmp_path, realtime=False, demo=False, store=False,
                             visibility_cap=cap)
    backend = ShortSightBackend(sight_m=1.5)
    runtime = Runtime(settings, backend=backend, planner=GoalPlanner(speed_mps=3.0))
    runtime.add_mission(15.0, 0.0, 0.5)
    for _ in range(10):
        tick = runtime.tick().decision
        if tick is not None and any(r.startswith("visibility cap") for r in tick.reasons):
            break
    app = create_app(settings, runtime=runtime)
    app.state.runtime = runtime  # no lifespan: no loop thread, the ticks above are all there are
    state = TestClient(app).get("/api/state").json()
    caps = [r for r in state["safety"] if r.startswith("visibility cap")]
    decision = runtime.snapshot.decision
    assert decision is not None
    sent = backend.sent[-1].v_mps
    if cap:
        # the sensors see 1.5 m from the centre: unseen space starts about 1.2 m ahead of the body
        assert 1.1 <= decision.unseen_ahead_m <= 1.3
        hold_s = 1.0 / settings.tick_hz
        bound = stopping_speed_mps(decision.unseen_ahead_m, settings.visibility_reaction_s + hold_s,
                                   settings.accel_max_mps2, settings.visibility_margin_m)
        assert sent == pytest.approx(bound) and sent < 3.0
        assert caps == [f"visibility cap {bound:.2f} m/s (unseen space {decision.unseen_ahead_m:.2f} m ahead)"]
        assert state["command"]["v"] == pytest.approx(sent, abs=1e-3)
    else:
        assert caps == [] and sent > 2.0


def test_free_regions_are_labelled_once_per_static_map(monkeypatch: pytest.MonkeyPatch) -> None:
    import app.visibility_cap as vc

    calls: list[tuple[int, ...]] = []
    real_label = vc.ndimage.label

    def counting_label(free: np.ndarray) -> tuple[np.ndarray, int]:
        calls.append(free.shape)
        return real_label(free)

    monkeypatch.setattr(vc.ndimage, "label", counting_label)
    world = World().hide_x(4.0)
    governor = SafetyGovernor(limits())
    robot = RobotState(2.0, 0.05, 0.0)
    for i in range(5):
        governor.planner_command(Command(3.0, 0.0), 0.1 * i)
        governor.govern(0.1 * i, robot, (), RADIUS_M, obs=world.obs(robot))
    assert len(calls) == 1
    world.occupied = world.occupied.copy()  # the same map in a new array: no new labels
    governor.planner_command(Command(3.0, 0.0), 0.5)
    governor.govern(0.5, robot, (), RADIUS_M, obs=world.obs(robot))
    assert len(calls) == 1
    world.occupied[10:14, 60:64] = True  # a new obstacle, written into the same array: a new map
    governor.planner_command(Command(3.0, 0.0), 0.6)
    governor.govern(0.6, robot, (), RADIUS_M, obs=world.obs(robot))
    assert len(calls) == 2


def test_experiment_episodes_do_not_run_the_governor() -> None:
    """The arms measure the planners: the episode runner never loads the governor (or its cap)."""
    import subprocess
    import sys

    code = ("import sys, experiments.episode, experiments.sweeps.runner; "
            "print(sorted(m for m in sys.modules if m in ('app.safety', 'app.visibility_cap', 'app.runtime')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True, cwd=Path(__file__).resolve().parents[2])
    assert out.stdout.strip() == "[]"
