"""Replayed recorded crowds (``sim.replay``): the ETH/UCY reader, interpolation, people appearing and leaving,
the plaza scenario, and replayed people in the simulator (seen, occluding, not reacting to the robot)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.state import Command, RobotState
from sim.backend import SimBackend
from sim.replay import (
    FRAME_PERIOD_S,
    PARKED_X_M,
    ReplayCrowd,
    ReplayError,
    plaza_offset,
    plaza_scenario,
    read_recording,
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
