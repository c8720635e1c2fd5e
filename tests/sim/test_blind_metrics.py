"""Metrics of leaping blind on hand-built scenes: late detections, hidden contacts, blind overspeed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.state import Command, GridSpec
from sim.backend import SimBackend
from sim.blind_metrics import REACTION_S, BlindMetrics, safe_speed_mps
from sim.scenarios import HumanSpec
from sim.world import Box
from tests.scenes import placed_scenario

RES_M = 0.05
#: A 30 m x 3 m hallway: walls at |y| >= 1.5 m.
GRID = GridSpec(origin_x_m=-5.0, origin_y_m=-1.75, resolution_m=RES_M, rows=70, cols=700)
DT_S = 0.1
BRAKE_MPS2 = 2.0
ROBOT_R_M = 0.3
HUMAN_R_M = 0.25


def _walls() -> np.ndarray:
    _, ys = GRID.cell_centres()
    occupied = np.zeros((GRID.rows, GRID.cols), dtype=bool)
    occupied[np.abs(ys) >= 1.5, :] = True
    return occupied


def _cells(x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
    """Rows and columns of the cells whose centres lie in ``[x0, x1] x [y0, y1]``."""
    xs, ys = GRID.cell_centres()
    cols = np.flatnonzero((xs >= x0) & (xs <= x1))
    rows = np.flatnonzero((ys >= y0) & (ys <= y1))
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def _metrics(static: np.ndarray | None = None) -> BlindMetrics:
    return BlindMetrics(GRID, _walls() if static is None else static, brake_mps2=BRAKE_MPS2, v_max_mps=3.0)


def _all_visible() -> np.ndarray:
    return np.ones((GRID.rows, GRID.cols), dtype=bool)


def _observe(m: BlindMetrics, t: float, human_x: float, seen: bool, *, v_mps: float = 3.0, human_vx: float = 0.0,
             visible: np.ndarray | None = None, human_y: float = 0.0) -> None:
    """One sensor update: robot at the origin heading +x at ``v_mps``, one human on its line (or ``human_y`` off it)."""
    m.observe(
        t, np.zeros(2), 0.0, v_mps, ROBOT_R_M,
        np.array([7]), np.array([[human_x, human_y]]), np.array([[human_vx, 0.0]]), np.array([HUMAN_R_M]),
        np.array([seen]), _all_visible() if visible is None else visible,
    )


def _reveal(m: BlindMetrics, hidden_ticks: int, human_x: float, *, human_vx: float = 0.0, human_y: float = 0.0) -> None:
    """Seen at t = 0, hidden for ``hidden_ticks`` sensor updates, then seen again at ``(human_x, human_y)``."""
    _observe(m, 0.0, 30.0, True)
    for k in range(1, hidden_ticks + 1):
        _observe(m, k * DT_S, 30.0, False)
    _observe(m, (hidden_ticks + 1) * DT_S, human_x, True, human_vx=human_vx, human_y=human_y)


# -- late detections -----------------------------------------------------------------
def test_a_walker_revealed_1m_ahead_of_a_robot_at_3mps_is_a_late_detection() -> None:
    m = _metrics()
    _reveal(m, hidden_ticks=10, human_x=1.0)
    assert m.as_dict()["late_detections"] == 1


def test_a_late_detection_on_the_robots_line_is_a_late_conflict() -> None:
    m = _metrics()
    _reveal(m, hidden_ticks=10, human_x=1.0)
    assert (m.late_detections, m.late_conflicts) == (1, 1)


def test_a_person_seen_late_well_off_the_robots_path_is_a_late_detection_but_no_conflict() -> None:
    # 1.5 m ahead, 1.2 m to the side, standing: the line of sight closes at about 2.3 m/s (the
    # robot's own 3 m/s projected), so time to contact 0.5 s < 1.8 s needed; but driving on at
    # 3 m/s the robot passes 1.2 m from the person's centre, a body gap of 0.65 m > 0.5 m.
    m = _metrics()
    _reveal(m, hidden_ticks=10, human_x=1.5, human_y=1.2)
    assert (m.late_detections, m.late_conflicts) == (1, 0)
    closer = _metrics()
    _reveal(closer, hidden_ticks=10, human_x=1.5, human_y=0.9)  # gap 0.35 m at the closest: a conflict
    assert (closer.late_detections, closer.late_conflicts) == (1, 1)


def test_the_same_walker_revealed_20m_ahead_is_not() -> None:
    m = _metrics()
    _reveal(m, hidden_ticks=10, human_x=20.0)
    assert m.as_dict()["late_detections"] == 0


def test_a_human_seen_for_the_first_time_1m_ahead_is_a_late_detection() -> None:
    m = _metrics()
    _observe(m, 0.0, 1.0, False)
    _observe(m, DT_S, 1.0, True)
    _observe(m, 2 * DT_S, 1.0, True)
    assert m.late_detections == 1


@pytest.mark.parametrize(("hidden_ticks", "late"), [(1, 0), (4, 0), (5, 1)])
def test_only_a_break_of_at_least_half_a_second_makes_a_human_hidden(hidden_ticks: int, late: int) -> None:
    # One unseen update (a 0.1 s flicker) is not hiding; five (0.5 s) are.
    m = _metrics()
    _reveal(m, hidden_ticks=hidden_ticks, human_x=1.0)
    assert m.late_detections == late


def test_a_human_walking_away_faster_than_the_robot_is_not_late() -> None:
    m = _metrics()
    _reveal(m, hidden_ticks=10, human_x=1.0, human_vx=3.5)
    assert m.late_detections == 0


def test_the_threshold_is_reaction_plus_stopping_time() -> None:
    # At 3 m/s with a 2 m/s^2 brake the robot needs 0.3 + 1.5 = 1.8 s; a standing
    # human at gap g is reached in g / 3 s: late below a gap of 5.4 m.
    need_s = REACTION_S + 3.0 / BRAKE_MPS2
    counts = []
    for gap in (3.0 * need_s - 0.1, 3.0 * need_s + 0.1):
        m = _metrics()
        _reveal(m, hidden_ticks=10, human_x=gap + ROBOT_R_M + HUMAN_R_M)
        counts.append(m.late_detections)
    assert counts == [1, 0]


# -- hidden collisions and personal-space entries ---------------------------------------
def _approach(m: BlindMetrics, seen_at: list[bool], t0: float = 0.0) -> None:
    """Sensor updates with ``seen_at[k]`` at ``t0 + k DT``; the human stays 5 m ahead until the last one,
    then the robot touches it (gap 0) in the physics step that follows."""
    t = t0
    for seen in seen_at:
        _observe(m, t, 5.0, seen, v_mps=1.0)
        m.step(DT_S, t + DT_S, np.zeros(2), 1.0, ROBOT_R_M, np.array([7]), np.array([[5.0, 0.0]]), np.array([HUMAN_R_M]))
        t += DT_S
    contact_x = ROBOT_R_M + HUMAN_R_M
    m.step(DT_S, t + DT_S, np.zeros(2), 1.0, ROBOT_R_M, np.array([7]), np.array([[contact_x, 0.0]]), np.array([HUMAN_R_M]))


def test_a_collision_with_a_human_hidden_1s_before_counts_as_hidden() -> None:
    m = _metrics()
    # Seen, hidden for 1 s, then seen again for 0.5 s before the contact.
    _approach(m, [True] * 5 + [False] * 10 + [True] * 5)
    assert (m.hidden_collisions, m.hidden_ps_entries) == (1, 1)


def test_a_collision_with_a_human_hidden_at_the_contact_counts_as_hidden() -> None:
    m = _metrics()
    _approach(m, [True] * 5 + [False] * 10)
    assert (m.hidden_collisions, m.hidden_ps_entries) == (1, 1)


def test_a_collision_with_a_human_seen_throughout_does_not() -> None:
    m = _metrics()
    _approach(m, [True] * 20)
    assert (m.hidden_collisions, m.hidden_ps_entries) == (0, 0)


@pytest.mark.parametrize(("seen_at", "hidden"), [
    # A 0.1 s flicker just before the contact is not hiding.
    ([True] * 18 + [False] + [True], 0),
    # A 1 s spell that ended 2.6 s before the contact is outside the window.
    ([True] * 5 + [False] * 10 + [True] * 25, 0),
    # One that ended 1.4 s before still has 0.6 s inside the 2 s window ...
    ([True] * 5 + [False] * 10 + [True] * 13, 1),
    # ... one that ended 1.6 s before only 0.4 s.
    ([True] * 5 + [False] * 10 + [True] * 15, 0),
])
def test_the_hiding_must_be_half_a_second_within_the_two_seconds_before(seen_at: list[bool], hidden: int) -> None:
    m = _metrics()
    _approach(m, seen_at)
    assert m.hidden_collisions == hidden


# -- blind overspeed ------------------------------------------------------------------
def _drive(m: BlindMetrics, v_mps: float, visible: np.ndarray, seconds: float = 1.0) -> float:
    """Hold the robot at the origin heading +x at ``v_mps`` (no human), one sensor update per step."""
    far = np.array([[1e4, 0.0]])
    t = 0.0
    for _ in range(int(round(seconds / DT_S))):
        m.observe(t, np.zeros(2), 0.0, v_mps, ROBOT_R_M, np.array([0]), far, np.zeros((1, 2)), np.array([HUMAN_R_M]), np.array([False]), visible)
        m.step(DT_S, t + DT_S, np.zeros(2), v_mps, ROBOT_R_M, np.array([0]), far, np.array([HUMAN_R_M]))
        t += DT_S
    return float(m.as_dict()["blind_overspeed"])


def _unseen_beyond(x_m: float) -> np.ndarray:
    visible = _all_visible()
    visible[_cells(x_m, 30.0, -1.5, 1.5)] = False
    return visible


def test_blind_overspeed_is_zero_with_all_free_space_visible() -> None:
    assert _drive(_metrics(), 3.0, _all_visible()) == 0.0


def test_blind_overspeed_grows_with_speed_towards_unseen_space() -> None:
    # Unseen space starts 1 m ahead of the robot's front: v_safe(1 m) ~ 1.49 m/s.
    visible = _unseen_beyond(ROBOT_R_M + 1.0)
    values = [_drive(_metrics(), v, visible) for v in (1.0, 2.0, 3.0)]
    assert values[0] == 0.0
    assert 0.0 < values[1] < values[2]
    d_m = 1.0 + RES_M / 2  # the first unseen cell centre is half a cell past the edge
    assert values[2] == pytest.approx(3.0 - safe_speed_mps(d_m, REACTION_S, BRAKE_MPS2), abs=1e-5)


def test_blind_overspeed_ignores_a_closed_room_but_not_one_with_an_open_door() -> None:
    # A room 2 m ahead whose walls the robot faces; its inside is unseen.
    closed = _walls()
    closed[_cells(2.0, 5.0, -1.0, 1.0)] = True
    closed[_cells(2.1, 4.9, -0.9, 0.9)] = False
    visible = _all_visible()
    visible[_cells(2.1, 4.9, -0.9, 0.9)] = False
    open_door = closed.copy()
    open_door[_cells(2.0, 2.1, -0.5, 0.5)] = False
    assert _drive(_metrics(closed), 3.0, visible) == 0.0
    assert _drive(_metrics(open_door), 3.0, visible) > 0.0


def test_cells_under_a_seen_humans_body_are_not_unseen_space() -> None:
    # Only the inside of the seen human's disc 1 m ahead is unseen: that is the human, not blind space.
    m = _metrics()
    visible = _all_visible()
    xs, ys = GRID.cell_centres()
    visible &= np.hypot(xs[None, :] - 1.0, ys[:, None]) > HUMAN_R_M
    for k in range(10):
        _observe(m, k * DT_S, 1.0, True, v_mps=3.0, visible=visible)
        m.step(DT_S, (k + 1) * DT_S, np.zeros(2), 3.0, ROBOT_R_M, np.array([7]), np.array([[1.0, 0.0]]), np.array([HUMAN_R_M]))
    assert m.blind_overspeed_m == 0.0
    _observe(m, 1.0, 1.0, False, v_mps=3.0, visible=visible)
    m.step(DT_S, 1.1, np.zeros(2), 3.0, ROBOT_R_M, np.array([7]), np.array([[1.0, 0.0]]), np.array([HUMAN_R_M]))
    assert m.blind_overspeed_m > 0.0


# -- through the simulator backend ------------------------------------------------------
@pytest.mark.parametrize("lane_y_m", [0.0, -1.1])
def test_full_speed_down_an_empty_hallway_is_not_blind(lane_y_m: float) -> None:
    # Also next to a wall (0.1 m clearance): the wall's grazing rays leave no unseen free cells ahead.
    sim = SimBackend(placed_scenario((), robot_start=(2.0, lane_y_m, 0.0)), stop_on_collision=False)
    for _ in range(40):
        sim.observe()
        sim.send(Command(3.0, 0.0))
        sim.advance(DT_S)
    m = sim.metrics()
    assert sim.robot_state.v_mps == pytest.approx(3.0)
    assert {k: m[k] for k in ("late_detections", "hidden_collisions", "hidden_ps_entries", "blind_overspeed")} == {
        "late_detections": 0, "hidden_collisions": 0, "hidden_ps_entries": 0, "blind_overspeed": 0.0
    }


def test_a_robot_centre_on_an_occupied_cell_uses_the_free_space_around_it() -> None:
    # A rasterised obstacle under the robot's centre (a cell the body overlaps) must not hide the hallway.
    static = _walls()
    static[_cells(-0.05, 0.05, -0.05, 0.05)] = True
    visible = _unseen_beyond(ROBOT_R_M + 1.0)
    assert _drive(_metrics(static), 3.0, visible) == pytest.approx(_drive(_metrics(), 3.0, visible))
    assert _drive(_metrics(static), 3.0, visible) > 0.0


def _drive_past_box(with_box: bool) -> dict[str, object]:
    """Full speed along y = -0.9 past a person standing at (9.5, 0.5), optionally behind a box."""
    person = HumanSpec(x_m=9.5, y_m=0.5, direction=1, speed_mps=0.0, lane_y_m=0.5)
    scenario = placed_scenario((person,), robot_start=(2.0, -0.9, 0.0))
    if with_box:
        scenario = dataclasses.replace(scenario, obstacles=(Box(8.0, -0.3, 8.5, 1.5),))
    sim = SimBackend(scenario, stop_on_collision=False)
    for _ in range(30):
        sim.observe()
        sim.send(Command(3.0, 0.0))
        sim.advance(DT_S)
    return sim.metrics()


def test_a_person_stepping_into_view_from_behind_a_box_at_speed_is_a_late_detection() -> None:
    # Through SimBackend's real sensors: the box hides the person until the robot is about 2 m
    # away; in the open the person is seen from the start, while the robot still stands.
    assert _drive_past_box(with_box=True)["late_detections"] == 1
    assert _drive_past_box(with_box=False)["late_detections"] == 0
