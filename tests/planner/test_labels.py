"""Maneuver labels on hand-made plans: they name what the plan does relative to the walker ahead."""

from __future__ import annotations

import numpy as np

from planner.labels import ManeuverLabeler
from planner.state import HumanTrack, Maneuver, RobotState

GOAL = np.array([40.0, -0.75])
T = 30


def _walker(x: float, y: float = -0.75, vx: float = 0.5) -> HumanTrack:
    pos = np.array([x, y])
    return HumanTrack(1, pos, np.array([vx, 0.0]), pos[None, :], 0.1)


def _mean_path(track: HumanTrack) -> np.ndarray:
    steps = 0.1 * np.arange(1, T + 1)[:, None]
    return (track.position_W + track.velocity_W * steps)[None]  # (1, T, 2)


def _plan(x0: float, y0: float, vx: float, y_end: float, y_by_1s: float | None = None) -> np.ndarray:
    """A plan moving at vx along x and from y0 to y_end, reaching y_by_1s after 1 s."""
    t = 0.1 * np.arange(T + 1)
    x = x0 + vx * t
    if y_by_1s is None:
        y = y0 + (y_end - y0) * t / t[-1]
    else:
        y = np.where(t <= 1.0, y0 + (y_by_1s - y0) * t, y_by_1s + (y_end - y_by_1s) * (t - 1.0) / 2.0)
    return np.stack([x, y], axis=1)


def _label(lab: ManeuverLabeler, robot_xy: tuple[float, float], walker: HumanTrack, plan: np.ndarray):
    robot = RobotState(robot_xy[0], robot_xy[1], 0.0, 1.0)
    return lab.label(robot, GOAL, plan, (walker,), _mean_path(walker), 3.0, 10)


def test_empty_hallway_is_cruise_and_a_plan_behind_the_walker_is_follow() -> None:
    lab = ManeuverLabeler()
    robot = RobotState(5.0, -0.75, 0.0, 1.0)
    assert lab.label(robot, GOAL, _plan(5.0, -0.75, 3.0, -0.75), (), np.zeros((0, T, 2)), 3.0).maneuver is Maneuver.CRUISE
    walker = _walker(7.0)
    assert _label(lab, (5.0, -0.75), walker, _plan(5.0, -0.75, 0.5, -0.75)).maneuver is Maneuver.FOLLOW
    # A fast walker ahead does not block: cruise.
    assert _label(ManeuverLabeler(), (5.0, -0.75), _walker(7.0, vx=2.9), _plan(5.0, -0.75, 2.9, -0.75)).maneuver is Maneuver.CRUISE


def test_edging_out_behind_the_walker_is_a_peek_and_getting_beside_is_a_pass() -> None:
    lab = ManeuverLabeler()
    walker = _walker(7.0)
    peek = _plan(5.0, -0.75, 0.6, 0.2, y_by_1s=-0.4)
    assert _label(lab, (5.0, -0.75), walker, peek).maneuver is Maneuver.PEEK
    # Beside the walker with clearance: a pass.
    beside = _walker(7.0)
    assert _label(lab, (7.2, 0.4), beside, _plan(7.2, 0.4, 2.5, 0.4)).maneuver is Maneuver.PASS


def test_a_peek_that_returns_behind_the_same_walker_is_one_failed_peek() -> None:
    lab = ManeuverLabeler()
    walker = _walker(7.0)
    assert _label(lab, (5.0, -0.75), walker, _plan(5.0, -0.75, 0.6, 0.2, y_by_1s=-0.4)).maneuver is Maneuver.PEEK
    assert _label(lab, (5.2, 0.0), walker, _plan(5.2, 0.0, 0.5, 0.3, y_by_1s=0.1)).maneuver is Maneuver.PEEK
    back = _label(lab, (5.4, 0.1), walker, _plan(5.4, 0.1, 0.5, -0.75, y_by_1s=-0.4))
    assert back.maneuver is Maneuver.MERGE and back.failed_peek
    again = _label(lab, (5.6, -0.4), walker, _plan(5.6, -0.4, 0.5, -0.75, y_by_1s=-0.7))
    assert again.maneuver is Maneuver.MERGE and not again.failed_peek
    settled = _label(lab, (5.8, -0.72), walker, _plan(5.8, -0.72, 0.5, -0.75))
    assert settled.maneuver is Maneuver.FOLLOW and not settled.failed_peek


def test_merging_in_front_after_a_pass_is_not_a_failed_peek_and_reset_forgets() -> None:
    lab = ManeuverLabeler()
    walker = _walker(7.0)
    assert _label(lab, (5.0, -0.75), walker, _plan(5.0, -0.75, 0.5, -0.75)).maneuver is Maneuver.FOLLOW
    assert _label(lab, (7.0, 0.5), walker, _plan(7.0, 0.5, 2.5, 0.5)).maneuver is Maneuver.PASS
    ahead = _walker(7.0)
    merge = _label(lab, (8.0, 0.5), ahead, _plan(8.0, 0.5, 2.5, -0.75, y_by_1s=0.0))
    assert merge.maneuver is Maneuver.MERGE and not merge.failed_peek
    lab.reset()
    assert _label(lab, (8.0, 0.5), ahead, _plan(8.0, 0.5, 2.5, -0.75)).maneuver is Maneuver.CRUISE
