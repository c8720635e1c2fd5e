"""Replayed recorded crowds (``sim.replay``): the ETH/UCY reader, interpolation, people appearing and leaving,
the plaza scenario, replayed people in the simulator (seen, occluding, not reacting to the robot), and the
protocol variant ``walk-in/1`` (people walking in before their first annotated frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.state import Command, RobotState
from sim.backend import SimBackend
from sim.replay import (
    FRAME_PERIOD_S,
    PARKED_X_M,
    PLAZA_MARGIN_M,
    WALK_IN_EDGE_M,
    WALK_IN_MAX_S,
    ReplayCrowd,
    ReplayError,
    plaza_offset,
    plaza_scenario,
    read_recording,
    walk_in,
)
from sim.world import Hallway

# Person 1 walks +x at 2.5 m/s (1 m per 0.4 s frame) from frame 100 to 140; person 2 appears at frame 120,
# stands at (2, 3) and then steps to (2, 4), and leaves after frame 130. Rows are out of order on purpose.
HAND_WRITTEN = """\
120\t2\t2.0\t3.0
100\t1\t0.0\t0.0
110\t1\t1.0\t0.0
130\t2\t2.0\t4.0

120\t1\t2.0\t0.0
130\t1\t3.0\t0.0
140\t1\t4.0\t0.0
"""


@pytest.fixture
def recording_file(tmp_path: Path) -> Path:
    path = tmp_path / "scene.txt"
    path.write_text(HAND_WRITTEN)
    return path


def test_reader_sorts_rows_and_turns_frames_into_times(recording_file: Path) -> None:
    rec = read_recording(recording_file)
    assert rec.name == "scene"
    assert rec.frame_step == 10.0
    assert rec.first_frame == 100.0
    assert [t.ped_id for t in rec.tracks] == [1, 2]
    one, two = rec.tracks
    np.testing.assert_allclose(one.t_s, [0.0, 0.4, 0.8, 1.2, 1.6])
    np.testing.assert_allclose(one.xy_m[:, 0], [0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(two.t_s, [0.8, 1.2])
    assert one.duration_s == pytest.approx(1.6)
    assert one.path_length_m == pytest.approx(4.0)
    assert two.displacement_m == pytest.approx(1.0)


def test_frame_step_six_as_in_biwi_eth(tmp_path: Path) -> None:
    path = tmp_path / "eth.txt"
    path.write_text("780 1 0 0\n786 1 1 0\n792 1 2 0\n786 2 5 5\n798 2 5 6\n")
    rec = read_recording(path)
    assert rec.frame_step == 6.0
    np.testing.assert_allclose(rec.track(1).t_s, [0.0, 0.4, 0.8])
    # A person with a missing frame (786 -> 798 is two steps) keeps the true times.
    np.testing.assert_allclose(rec.track(2).t_s, [0.4, 1.2])


def test_replay_interpolates_between_frames_and_people_appear_and_leave(recording_file: Path) -> None:
    rec = read_recording(recording_file)
    hallway = Hallway(20.0, 20.0)
    crowd = ReplayCrowd(hallway, rec.tracks, offset_m=(10.0, -1.0), start_s=0.0)
    assert crowd.ids.tolist() == [1, 2]
    assert crowd.active.tolist() == [True, False]
    np.testing.assert_allclose(crowd.positions_W[0], [10.0, -1.0])
    assert crowd.positions_W[1, 0] == PARKED_X_M
    steps = []
    for _ in range(36):  # 0.05 s steps to t = 1.8 s
        crowd.step(0.05, np.array([12.0, -1.0]), np.array([0.0, 0.0]), 0.3)
        steps.append((round(crowd.time_s, 6), crowd.active.copy(), crowd.positions_W.copy(), crowd.velocities_W.copy()))
    by_t = {t: (a, p, v) for t, a, p, v in steps}
    # Between frames: linear, at the segment's slope.
    active, pos, vel = by_t[0.2]
    np.testing.assert_allclose(pos[0], [10.5, -1.0])
    np.testing.assert_allclose(vel[0], [2.5, 0.0])
    assert not active[1]
    # Person 2 appears at their first frame (0.8 s), steps 1 m in 0.4 s, and is gone after 1.2 s.
    active, pos, vel = by_t[0.8]
    assert active[1]
    np.testing.assert_allclose(pos[1], [12.0, 2.0])
    active, pos, vel = by_t[1.0]
    np.testing.assert_allclose(pos[1], [12.0, 2.5])
    np.testing.assert_allclose(vel[1], [0.0, 2.5])
    assert by_t[1.2][0][1]
    active, pos, vel = by_t[1.25]
    assert not active[1] and pos[1, 0] == PARKED_X_M and np.all(vel[1] == 0.0)
    # Person 1 ends at their last frame and leaves too.
    assert by_t[1.6][0][0]
    np.testing.assert_allclose(by_t[1.6][1][0], [14.0, -1.0])
    assert not by_t[1.8][0][0]


def test_replay_starts_mid_recording(recording_file: Path) -> None:
    rec = read_recording(recording_file)
    crowd = ReplayCrowd(Hallway(20.0, 20.0), rec.tracks, offset_m=(0.0, 0.0), start_s=1.0)
    assert crowd.active.tolist() == [True, True]
    np.testing.assert_allclose(crowd.positions_W, [[2.5, 0.0], [2.0, 3.5]])


def test_reader_rejects_bad_rows(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0 0\n10 1 1\n")
    with pytest.raises(ReplayError, match=r"bad.txt:2: expected four numbers"):
        read_recording(bad)
    twice = tmp_path / "twice.txt"
    twice.write_text("0 1 0 0\n0 1 1 0\n")
    with pytest.raises(ReplayError, match="same frame twice"):
        read_recording(twice)
    with pytest.raises(ReplayError, match="cannot read"):
        read_recording(tmp_path / "missing.txt")


def _long_file(tmp_path: Path) -> Path:
    """Person 1 walks 9 m along +x in 9 s (frames 0..90); person 2 walks the other way 2 m to the side."""
    rows = [f"{k * 10} 1 {k * 0.4:.3f} 0.0" for k in range(23)]
    rows += [f"{k * 10} 2 {8.8 - k * 0.4:.3f} 2.0" for k in range(23)]
    path = tmp_path / "two.txt"
    path.write_text("\n".join(rows) + "\n")
    return path


def test_plaza_scenario_puts_the_robot_in_the_persons_place(tmp_path: Path) -> None:
    rec = read_recording(_long_file(tmp_path))
    (dx, dy), length, width = plaza_offset(rec)
    assert length == pytest.approx(8.8 + 8.0) and width == pytest.approx(2.0 + 8.0)
    sc = plaza_scenario(rec, 1)
    x, y, theta = sc.robot_start
    assert (x, y) == pytest.approx((0.0 + dx, 0.0 + dy))
    assert theta == pytest.approx(0.0)
    assert sc.goal_xy == pytest.approx((8.8 + dx, dy))
    assert sc.goal_tolerance_m == 0.5
    assert sc.max_time_s == pytest.approx(3 * 22 * FRAME_PERIOD_S)
    assert sc.replay is not None
    assert [t.ped_id for t in sc.replay.tracks] == [2]
    with pytest.raises(ReplayError, match="no pedestrian 7"):
        plaza_scenario(rec, 7)


def test_replayed_people_are_seen_and_do_not_react_to_the_robot(tmp_path: Path) -> None:
    rec = read_recording(_long_file(tmp_path))
    sc = plaza_scenario(rec, 2)  # the robot replaces person 2; person 1 walks +x 2 m aside
    backend = SimBackend(sc)
    dx, dy = plaza_offset(rec)[0]
    obs = backend.observe()
    assert [t.track_id for t in obs.tracks] == [1]
    # Park the robot on person 1's line: they walk through it, exactly as recorded.
    backend.set_robot_state(RobotState(4.4 + dx, 0.0 + dy, 0.0))
    backend.send(Command(0.0, 0.0))
    for _ in range(60):
        backend.observe()
        backend.advance(0.1)
        t = backend.time_s
        if backend.crowd.active[0]:
            np.testing.assert_allclose(backend.crowd.positions_W[0], [0.4 * t / 0.4 + dx, dy], atol=1e-9)
        assert not backend.done
    m = backend.metrics()
    assert m["at_rest_contacts"] == 1 and m["at_fault_contacts"] == 0
    assert m["human_path_changes"] == 0


def test_replayed_people_occlude_each_other(tmp_path: Path) -> None:
    # Person 1 stands 3 m ahead of the robot's start, person 2 stands right behind them.
    rows = [f"{k * 10} 9 0.0 0.0" for k in range(2)] + [f"{k * 10} 9 0.4 0.0" for k in range(2, 3)]
    rows += [f"{k * 10} 1 3.0 0.0" for k in range(3)] + [f"{k * 10} 2 5.0 0.0" for k in range(3)]
    rows += [f"{k * 10} 3 3.0 3.0" for k in range(3)]
    path = tmp_path / "occ.txt"
    path.write_text("\n".join(rows) + "\n")
    backend = SimBackend(plaza_scenario(read_recording(path), 9))
    seen = sorted(t.track_id for t in backend.observe().tracks)
    assert seen == [1, 3]


# walk-in/1. Person 1 (the robot's) walks 8.8 m along y = 0; person 2 walks +x at 1.25 m/s (0.5 m a frame) from
# (2, 2) at frame 50 (t0 = 2.0 s); person 3 stands at (6, -2) from frame 30 (t0 = 1.2 s) and then walks off -y;
# person 4 enters at the box's left edge (0, -1) walking +x at 2.5 m/s from frame 100 (4.0 s).
WALK_IN_FILE = (
    [f"{k * 10} 1 {k * 0.4:.3f} 0.0" for k in range(23)]
    + [f"{(k + 5) * 10} 2 {2.0 + 0.5 * k:.3f} 2.0" for k in range(8)]
    + [f"{(k + 3) * 10} 3 6.0 -2.0" for k in range(3)]
    + [f"{(k + 6) * 10} 3 6.0 {-2.0 - 0.4 * k:.3f}" for k in range(4)]
    + [f"{(k + 10) * 10} 4 {1.0 * k:.3f} -1.0" for k in range(6)]
)


def _walk_in_recording(tmp_path: Path) -> Path:
    path = tmp_path / "walk_in.txt"
    path.write_text("\n".join(WALK_IN_FILE) + "\n")
    return path


def _crowd_at(sc: object, t_s: float) -> ReplayCrowd:
    replay = sc.replay  # type: ignore[attr-defined]
    return ReplayCrowd(Hallway(30.0, 30.0), replay.tracks, replay.offset_m, replay.start_s + t_s)


def test_a_walk_in_is_one_point_before_the_first_frame_on_the_first_segments_velocity(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    two = rec.track(2)
    walked = walk_in(two, 1.6, (-100.0, -100.0, 100.0, 100.0))
    # 1.6 s back at 1.25 m/s: 2 m before (2, 2), from t = 0.4 s; the recorded frames follow unchanged.
    np.testing.assert_allclose(walked.t_s, [0.4, *two.t_s])
    np.testing.assert_allclose(walked.xy_m, [[0.0, 2.0], *two.xy_m], atol=1e-12)
    assert walked.ped_id == 2
    # The rectangle cuts it short: its start may come no further back than x = 1.
    short = walk_in(two, 1.6, (1.0, -100.0, 100.0, 100.0))
    np.testing.assert_allclose(short.t_s[0], 2.0 - 0.8)
    np.testing.assert_allclose(short.xy_m[0], [1.0, 2.0])
    with pytest.raises(ValueError, match="> 0 s"):
        walk_in(two, 0.0, (-100.0, -100.0, 100.0, 100.0))


def test_walked_in_people_are_present_before_their_first_frame_at_constant_velocity(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    sc = plaza_scenario(rec, 1, entry="walk-in", walk_in_max_s=1.6)
    dx, dy = plaza_offset(rec)[0]
    ids = [t.ped_id for t in sc.replay.tracks]  # type: ignore[union-attr]
    assert ids == [2, 3, 4]
    two = ids.index(2)
    # Absent before the walk-in (0.4 s), then walking at their first segment's velocity, ending at the first frame.
    assert not _crowd_at(sc, 0.35).active[two]
    for t in (0.4, 1.0, 1.6, 2.0):
        crowd = _crowd_at(sc, t)
        assert crowd.active[two]
        np.testing.assert_allclose(crowd.positions_W[two], [2.0 - 1.25 * (2.0 - t) + dx, 2.0 + dy], atol=1e-9)
        np.testing.assert_allclose(crowd.velocities_W[two], [1.25, 0.0], atol=1e-9)
    # After the first frame: as recorded.
    np.testing.assert_allclose(_crowd_at(sc, 2.2).positions_W[two], [2.25 + dx, 2.0 + dy], atol=1e-9)
    # The same scene without the flag: people appear at their first frame, as before.
    plain = plaza_scenario(rec, 1)
    assert plain.replay is not None and plain.replay.tracks == tuple(t for t in rec.tracks if t.ped_id != 1)
    assert not _crowd_at(plain, 1.9).active[two] and _crowd_at(plain, 2.0).active[two]


def test_a_standing_person_stands_at_their_first_position_for_the_cap(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    sc = plaza_scenario(rec, 1, entry="walk-in", walk_in_max_s=1.0)
    dx, dy = plaza_offset(rec)[0]
    three = [t.ped_id for t in sc.replay.tracks].index(3)  # type: ignore[union-attr]
    # Their first segment is 0 m/s: no direction is invented, they stand at (6, -2) from 1.2 - 1.0 = 0.2 s.
    assert not _crowd_at(sc, 0.15).active[three]
    for t in (0.2, 0.7, 1.2):
        crowd = _crowd_at(sc, t)
        assert crowd.active[three]
        np.testing.assert_allclose(crowd.positions_W[three], [6.0 + dx, -2.0 + dy], atol=1e-9)
        np.testing.assert_allclose(crowd.velocities_W[three], [0.0, 0.0], atol=1e-9)
    # A one-frame person stands too.
    lone = walk_in(rec.track(2).__class__(7, np.array([3.0]), np.array([[1.0, 1.0]])), 2.0, (0.0, 0.0, 2.0, 2.0))
    np.testing.assert_allclose(lone.t_s, [1.0, 3.0])
    np.testing.assert_allclose(lone.xy_m, [[1.0, 1.0], [1.0, 1.0]])


def test_a_walk_in_starts_no_nearer_the_plaza_walls_than_its_edge_margin(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    sc = plaza_scenario(rec, 1, entry="walk-in", walk_in_max_s=WALK_IN_MAX_S + 60.0)
    four = next(t for t in sc.replay.tracks if t.ped_id == 4)  # type: ignore[union-attr]
    # Person 4 enters at the recording's left edge (x = 0) at 2.5 m/s: their walk-in reaches back to 0.5 m
    # inside the plaza's wall (4 m beyond the edge), 3.5 m in 1.4 s, however long the cap.
    inner = PLAZA_MARGIN_M - WALK_IN_EDGE_M
    np.testing.assert_allclose(four.xy_m[0], [-inner, -1.0])
    np.testing.assert_allclose(four.t_s[0], 4.0 - inner / 2.5)
    (dx, _dy), length, _width = plaza_offset(rec)
    assert 0.0 < four.xy_m[0][0] + dx < length


def test_the_walk_in_leaves_the_replaced_person_and_the_annotated_field_as_recorded(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    both = plaza_scenario(rec, 2, outside_field="unseen", field_margin_m=0.5, entry="walk-in")
    alone = plaza_scenario(rec, 2, outside_field="unseen", field_margin_m=0.5)
    assert both.robot_start == alone.robot_start and both.goal_xy == alone.goal_xy
    assert both.max_time_s == alone.max_time_s
    assert both.replay is not None and alone.replay is not None
    assert both.replay.unseen_outside == alone.replay.unseen_outside
    assert both.replay.start_s == alone.replay.start_s == pytest.approx(2.0)
    assert 2 not in [t.ped_id for t in both.replay.tracks]
    with pytest.raises(ReplayError, match="entry must be one of"):
        plaza_scenario(rec, 2, entry="teleport")
    with pytest.raises(ReplayError, match="walk-in cap"):
        plaza_scenario(rec, 2, entry="walk-in", walk_in_max_s=-1.0)
    # A negative margin is refused under every variant, the visible plaza's too (it has no field to grow).
    with pytest.raises(ReplayError, match="field margin"):
        plaza_scenario(rec, 2, field_margin_m=-1.0)


def _who_is_seen(sc: object, rec: object) -> dict[float, tuple[float | None, bool]]:
    """Person 2's recorded-frame x (None: absent) and whether the robot, parked at (2, 0) facing them, sees them."""
    backend = SimBackend(sc)  # type: ignore[arg-type]
    dx, dy = plaza_offset(rec)[0]  # type: ignore[arg-type]
    backend.set_robot_state(RobotState(2.0 + dx, 0.0 + dy, np.pi / 2))
    backend.send(Command(0.0, 0.0))
    out: dict[float, tuple[float | None, bool]] = {}
    two = backend.crowd.ids.tolist().index(2)
    for _ in range(23):
        obs = backend.observe()
        x = float(backend.crowd.positions_W[two][0] - dx) if backend.crowd.active[two] else None
        out[round(backend.time_s, 2)] = (x, 2 in [t.track_id for t in obs.tracks])
        backend.advance(0.1)
    return out


def test_under_the_unseen_field_a_walking_in_person_emerges_from_unseen_space(tmp_path: Path) -> None:
    rec = read_recording(_walk_in_recording(tmp_path))
    # The field is the hull of the annotated positions, not grown here; person 2's first frame (2, 2) is on its
    # edge and they walk in from x = -3 (4 s before it, at 2.0 s), outside it until then: present, not seen.
    unseen = _who_is_seen(plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=0.0, entry="walk-in"), rec)
    assert unseen[0.0][0] == pytest.approx(-0.5) and not unseen[0.0][1]
    assert unseen[1.9][0] == pytest.approx(1.875) and not unseen[1.9][1]
    assert unseen[2.1][0] == pytest.approx(2.125) and unseen[2.1][1]
    # On the visible plaza the same walk-in is seen from the start; without the walk-in nobody is there before 2 s.
    visible = _who_is_seen(plaza_scenario(rec, 1, entry="walk-in"), rec)
    assert visible[0.0] == (pytest.approx(-0.5), True)
    appear = _who_is_seen(plaza_scenario(rec, 1), rec)
    assert appear[1.9] == (None, False) and appear[2.1][1]
