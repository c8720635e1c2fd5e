"""The observation builder shared by the ``ros`` backend and ``replan-rosbag``, and the message parsers.

No network: scans and odometry are fed as rosbridge-style dicts. Walls that
keep returning become map and a return that moves on does not; visibility
follows the beams; tracks come from ``people_msgs/People`` (ids and velocities
as sent, any of the three frames) or a ``PoseArray`` (ids by association); a
map topic replaces the accumulated map; nothing later than a message is used
before it; malformed or wrongly framed messages are refused. Without a tracks
topic the people come from the lidar tracker on the scans: a walker is
tracked under one id, a tracked person who stops stays a person (their
returns never become map), a person nobody tracks becomes map and stays an
obstacle, and walls seen edge-on from a moving robot are no people.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from drivers.ros.messages import (
    MessageError,
    parse_map,
    parse_odom,
    parse_people,
    parse_scan,
    plain,
    twist_msg,
)
from drivers.ros.observation import HISTORY_DT_S, NotReady, ObservationBuilder, ScanFrame
from drivers.ros.people import ROS_DETECTOR, TrackerPeople, people_source
from perception import DetectorParams, FaultParams, PerceptionConfig
from planner.state import Command, HumanTrack
from tests.drivers.fake_rosbridge import quaternion, scan_ranges, stamp


def odom(t: float, x: float = 0.0, y: float = 0.0, yaw: float = 0.0, v: float = 0.0) -> dict:
    return {"header": {"stamp": stamp(t), "frame_id": "odom"}, "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": quaternion(yaw)}},
            "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}}


def scan(t: float, ranges: list[float | None], frame: str = "laser") -> dict:
    inc = 2 * math.pi / len(ranges)
    return {"header": {"stamp": stamp(t), "frame_id": frame}, "angle_min": -math.pi, "angle_increment": inc,
            "range_min": 0.05, "range_max": 10.0, "ranges": ranges}


def hallway_ranges(y: float = 0.0, width: float = 3.0, beams: int = 180) -> list[float | None]:
    out: list[float | None] = []
    for i in range(beams):
        dy = math.sin(-math.pi + i * 2 * math.pi / beams)
        r = (width / 2 - y) / dy if dy > 1e-9 else (-width / 2 - y) / dy if dy < -1e-9 else math.inf
        out.append(r if r < 10.0 else None)
    return out


def builder_with_walls(scans: int) -> ObservationBuilder:
    b = ObservationBuilder()
    for k in range(scans):
        b.add_odom(parse_odom(odom(100.0 + 0.1 * k)))
        b.add_scan(parse_scan(scan(100.0 + 0.1 * k, hallway_ranges())))
    return b


def test_nothing_before_odometry_and_a_scan() -> None:
    b = ObservationBuilder()
    with pytest.raises(NotReady, match="no odometry"):
        b.build()
    with pytest.raises(NotReady):
        b.add_scan(parse_scan(scan(1.0, hallway_ranges())))
    b.add_odom(parse_odom(odom(1.0)))
    with pytest.raises(NotReady, match="no laser scan"):
        b.build()


def test_walls_become_map_after_repeated_returns() -> None:
    once, thrice = builder_with_walls(1).build(), builder_with_walls(3).build()
    row, col = thrice.grid.world_to_cell(thrice.laser_W)
    assert not once.static_occupied[row, col].any()  # one return is not yet map
    assert thrice.static_occupied[row, col].mean() > 0.95
    assert thrice.static_occupied.sum() == len(set(zip(row.tolist(), col.tolist(), strict=True)))
    r0, c0 = thrice.grid.world_to_cell(np.array([[2.0, 0.0], [-2.0, 1.0]]))
    assert thrice.visible[r0, c0].all() and not thrice.static_occupied[r0, c0].any()
    assert thrice.time_s == pytest.approx(0.2)  # seconds since the first stamp


def test_a_return_that_moves_on_never_becomes_map() -> None:
    b = builder_with_walls(3)
    beams = 180
    for k in range(6):  # one extra return, 1 m further along y = 0 every scan (someone walking by)
        ranges = hallway_ranges()
        ranges[beams // 2] = 1.0 + k
        b.add_odom(parse_odom(odom(101.0 + 0.1 * k)))
        b.add_scan(parse_scan(scan(101.0 + 0.1 * k, ranges)))
    obs = b.build()
    r, c = obs.grid.world_to_cell(np.array([[1.0 + k, 0.0] for k in range(6)]))
    assert not obs.static_occupied[r, c].any()
    assert any(np.allclose(p, [6.0, 0.0]) for p in obs.laser_W)  # but the newest return is a laser hit


def test_the_robot_pose_and_laser_points_are_in_the_odometry_frame() -> None:
    b = ObservationBuilder()
    b.add_odom(parse_odom(odom(5.0, x=2.0, y=0.5, yaw=math.pi / 2, v=0.7)))
    ranges: list[float | None] = [None] * 4
    ranges[2] = 1.0  # angle 0 in the laser frame: straight ahead, i.e. +y in odom
    b.add_scan(parse_scan(scan(5.0, ranges)))
    obs = b.build()
    assert (obs.robot.x_m, obs.robot.y_m, obs.robot.theta_rad, obs.robot.v_mps) == pytest.approx(
        (2.0, 0.5, math.pi / 2, 0.7))
    assert obs.laser_W == pytest.approx(np.array([[2.0, 1.5]]))


def test_people_msgs_tracks_in_any_of_the_three_frames() -> None:
    b = builder_with_walls(1)
    b.add_odom(parse_odom(odom(101.0, x=1.0, yaw=math.pi)))
    for k, frame in enumerate(("odom", "base_link", "laser")):
        people = {"header": {"stamp": stamp(101.0 + 0.1 * k), "frame_id": frame},
                  "people": [{"name": frame, "position": {"x": 2.0, "y": 0.0, "z": 0.0},
                              "velocity": {"x": 1.0, "y": 0.0, "z": 0.0}, "reliability": 1.0,
                              "tagnames": [], "tags": []}]}
        b.add_people(parse_people(people, "people_msgs/People"))
    tracks = b.tracks(1.2)
    assert [t.track_id for t in tracks] == [1, 2, 3]
    by_id = {t.track_id: t for t in tracks}
    assert by_id[1].position_W == pytest.approx([2.0, 0.0]) and by_id[1].velocity_W == pytest.approx([1.0, 0.0])
    # base_link and laser: the robot at x = 1 facing -x, so 2 m ahead is x = -1, moving -x
    for tid in (2, 3):
        assert by_id[tid].position_W == pytest.approx([-1.0, 0.0], abs=1e-9)
        assert by_id[tid].velocity_W == pytest.approx([-1.0, 0.0], abs=1e-9)
    assert b.tracks(10.0) == ()  # not updated for longer than the track timeout


def test_pose_array_people_keep_their_ids_by_association_and_get_velocities() -> None:
    b = builder_with_walls(1)
    for k in range(10):
        t = 100.0 + 0.1 * k
        msg = {"header": {"stamp": stamp(t), "frame_id": "odom"},
               "poses": [{"position": {"x": 5.0 - 0.1 * k, "y": 0.5, "z": 0.0}, "orientation": quaternion(0.0)},
                         {"position": {"x": 1.0, "y": -1.0, "z": 0.0}, "orientation": quaternion(0.0)}]}
        b.add_people(parse_people(msg, "geometry_msgs/PoseArray"))
    tracks = b.tracks(0.9)
    assert [t.track_id for t in tracks] == [1, 2]
    walker, stander = tracks
    assert walker.velocity_W == pytest.approx([-1.0, 0.0], abs=1e-6)
    assert stander.velocity_W == pytest.approx([0.0, 0.0], abs=1e-6)
    assert walker.history_dt_s == HISTORY_DT_S and len(walker.history_W) == 10
    assert walker.history_W[0] == pytest.approx([5.0, 0.5]) and walker.history_W[-1] == pytest.approx([4.1, 0.5])


def test_the_people_source_seam_gets_each_scan_and_its_tracks_reach_the_observation() -> None:
    frames: list[ScanFrame] = []

    def detector(frame: ScanFrame) -> tuple[HumanTrack, ...]:
        frames.append(frame)
        p = frame.points_W[0]
        return (HumanTrack(track_id=9, position_W=p, velocity_W=np.zeros(2), history_W=p[None, :],
                           history_dt_s=HISTORY_DT_S),)

    b = ObservationBuilder(people_source=detector)
    b.add_odom(parse_odom(odom(1.0)))
    b.add_scan(parse_scan(scan(1.0, hallway_ranges())))
    b.add_scan(parse_scan(scan(1.1, hallway_ranges())))
    assert len(frames) == 2 and frames[1].time_s == pytest.approx(0.1)
    assert frames[1].points_W.shape == (len(b.build().laser_W), 2)
    assert [t.track_id for t in b.build().tracks] == [9]


def test_a_map_topic_replaces_the_accumulated_map() -> None:
    b = builder_with_walls(3)
    data = [0] * (40 * 20)
    data[5 * 40 + 7] = 100
    msg = {"header": {"stamp": stamp(100.5), "frame_id": "odom"},
           "info": {"resolution": 0.25, "width": 40, "height": 20,
                    "origin": {"position": {"x": -5.0, "y": -2.5, "z": 0.0}, "orientation": quaternion(0.0)}},
           "data": data}
    b.add_map(parse_map(msg, "odom"))
    b.add_scan(parse_scan(scan(100.6, hallway_ranges())))
    obs = b.build()
    assert (obs.grid.rows, obs.grid.cols, obs.grid.resolution_m) == (20, 40, 0.25)
    assert np.flatnonzero(obs.static_occupied).tolist() == [5 * 40 + 7]
    assert obs.visible.any()


def test_the_map_window_follows_the_robot() -> None:
    b = builder_with_walls(3)
    x0 = b.build().grid.origin_x_m
    b.add_odom(parse_odom(odom(101.0, x=12.0)))
    b.add_scan(parse_scan(scan(101.0, hallway_ranges())))
    obs = b.build()
    assert obs.grid.origin_x_m > x0 and bool(obs.grid.contains(obs.robot.position_W))
    r, c = obs.grid.world_to_cell(np.array([[1.0, 1.5]]))  # a wall cell seen from the start: still map
    assert obs.static_occupied[r, c].all()


@pytest.mark.parametrize(
    ("msg", "match"),
    [
        ({"header": {"stamp": stamp(1.0), "frame_id": "laser"}, "ranges": "garbage"}, "ranges"),
        ({"data": "a std_msgs/String"}, "missing field"),
        (scan(1.0, [1.0, "x"]), "not a number"),  # type: ignore[list-item]
        (scan(1.0, [1.0, 2.0], frame="camera"), "expected 'laser'"),
        ({**scan(1.0, [1.0]), "angle_increment": 0.0}, "angle increment"),
    ],
)
def test_malformed_scans_are_refused(msg: dict, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        parse_scan(msg, "laser")


def test_odometry_in_the_wrong_frames_is_refused_and_null_ranges_are_no_return() -> None:
    with pytest.raises(MessageError, match="child_frame_id"):
        parse_odom({**odom(1.0), "child_frame_id": "wheel"}, "odom", "base_link")
    with pytest.raises(MessageError, match="not finite"):
        parse_odom({**odom(1.0), "pose": {"pose": {"position": {"x": math.nan, "y": 0.0},
                                                    "orientation": quaternion(0.0)}}})
    s = parse_scan(scan(2.5, [None, 1.0, 20.0]))
    assert s.stamp_s == pytest.approx(2.5) and s.hits.tolist() == [False, True, False]


def test_rosbags_objects_parse_like_rosbridge_json_and_the_twist_out() -> None:
    from app.ros.bag import to_ros, typestore

    store = typestore("humble")
    msg = to_ros(store, "nav_msgs/msg/Odometry", {**odom(3.25, x=1.5, yaw=0.3)})
    assert parse_odom(plain(msg)) == parse_odom(odom(3.25, x=1.5, yaw=0.3))
    assert twist_msg(Command(0.5, -0.1), stamped=False) == {
        "linear": {"x": 0.5, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": -0.1}}
    stamped = twist_msg(Command(0.5, -0.1), stamped=True, frame="base_link", t_s=12.5)
    assert stamped["header"] == {"stamp": {"sec": 12, "nanosec": 500_000_000}, "frame_id": "base_link"}


def walk(b: ObservationBuilder, seconds: float, walker: Callable[[float], tuple[float, float]] | None,
         robot_speed_mps: float = 0.0, beams: int = 720, hz: float = 10.0) -> list[tuple[HumanTrack, ...]]:
    """Feed ``seconds`` of a hallway (robot along y = 0, a walker at ``walker(t)``); each scan's tracks."""
    out = []
    for k in range(int(round(seconds * hz))):
        t = k / hz
        x = robot_speed_mps * t
        ranges = scan_ranges(x, 0.0, 0.0, 3.0, beams, [walker(t)] if walker else [])
        b.add_odom(parse_odom(odom(100.0 + t, x=x, v=robot_speed_mps)))
        b.add_scan(parse_scan(scan(100.0 + t, [float(r) if math.isfinite(r) else None for r in ranges])))
        out.append(b.build().tracks)
    return out


def test_without_a_tracks_topic_the_lidar_tracker_tracks_a_walker_under_one_id() -> None:
    b = ObservationBuilder()  # the default people source: the lidar tracker
    assert isinstance(b.people_source, TrackerPeople)
    frames = walk(b, 4.0, lambda t: (6.0 - t, 0.5), robot_speed_mps=0.5)
    assert [len(f) for f in frames] == [0, 0] + [1] * 38  # confirmed on the third scan
    assert {h.track_id for f in frames for h in f} == {1}
    (last,) = frames[-1]
    assert last.position_W == pytest.approx([6.0 - 3.9, 0.5], abs=0.03)
    assert last.velocity_W == pytest.approx([-1.0, 0.0], abs=0.05)
    assert b.people_source.perception.tracker.params.lidar_range_m == 10.0  # the scans' range_max


def test_the_ros_tracker_has_no_latency_and_a_configured_one_is_predicted_to_the_scan_stamp() -> None:
    assert TrackerPeople().perception.config.faults.latency_s == 0.0  # a robot's lidar: tracks as of each scan
    late = TrackerPeople(PerceptionConfig(mode="tracker", faults=FaultParams(0.0, 0.0, 0.0, 0.2),
                                          detector=ROS_DETECTOR))  # the detections 0.2 s (two scans) late
    frames = walk(ObservationBuilder(people_source=late), 3.0, lambda t: (6.0 - 1.5 * t, 0.5))
    assert [len(f) for f in frames] == [0, 0, 0, 0] + [1] * 26  # confirmed two scans later than without latency
    for k in range(15, 30):
        (track,) = frames[k]
        # Where the walker is at the scan's stamp, not the 0.3 m behind where the late detections put it.
        assert track.position_W == pytest.approx([6.0 - 1.5 * k / 10, 0.5], abs=0.06)


def test_a_tracked_person_who_stops_stays_a_person_and_never_becomes_map() -> None:
    def stop_and_go(t: float) -> tuple[float, float]:  # walks 1 s, stands 2 s, walks on
        return (5.0 - min(t, 1.0) - max(t - 3.0, 0.0), 0.5)

    tracked = ObservationBuilder()
    frames = walk(tracked, 4.0, stop_and_go)
    assert all(len(f) == 1 for f in frames[2:]) and {h.track_id for f in frames for h in f} == {1}
    standing = frames[29][0]  # 2.9 s: two seconds standing at (4, 0.5)
    assert standing.position_W == pytest.approx([4.0, 0.5], abs=0.03)
    assert np.hypot(*standing.velocity_W) < 0.05
    obs = tracked.build()
    body = obs.laser_W[np.hypot(*(obs.laser_W - [3.0, 0.5]).T) < 0.3]
    row, col = obs.grid.world_to_cell(body)
    assert len(body) >= 10 and not obs.static_occupied[row, col].any()

    untracked = ObservationBuilder(people_source=people_source("none"))
    walk(untracked, 3.0, stop_and_go)
    obs = untracked.build()
    body = obs.laser_W[np.hypot(*(obs.laser_W - [4.0, 0.5]).T) < 0.3]
    row, col = obs.grid.world_to_cell(body)
    assert len(body) >= 10 and obs.static_occupied[row, col].all()  # nobody tracks it: an obstacle in the map


def test_a_person_the_tracker_misses_becomes_map_and_stays_an_obstacle() -> None:
    blind = TrackerPeople(PerceptionConfig(mode="tracker", faults=FaultParams(1.0, 0.0, 0.0, 0.0),
                                           detector=ROS_DETECTOR))  # every detection dropped
    b = ObservationBuilder(people_source=blind)
    frames = walk(b, 1.0, lambda t: (4.0, 0.5))
    assert all(f == () for f in frames)
    obs = b.build()
    body = obs.laser_W[np.hypot(*(obs.laser_W - [4.0, 0.5]).T) < 0.3]
    row, col = obs.grid.world_to_cell(body)
    assert len(body) >= 10 and obs.static_occupied[row, col].all()


@pytest.mark.parametrize("beams", [180, 720, 1440])
def test_walls_seen_edge_on_from_a_moving_robot_are_no_people(beams: int) -> None:
    frames = walk(ObservationBuilder(), 6.0, None, robot_speed_mps=1.0, beams=beams)
    assert all(f == () for f in frames)
    # the simulator's detector (no edge-on rule, a map that holds every wall) takes the sparse
    # far wall returns, which the accumulated map does not hold yet, for people
    sim_like = TrackerPeople(PerceptionConfig(mode="tracker", faults=FaultParams.none(), detector=DetectorParams()))
    frames = walk(ObservationBuilder(people_source=sim_like), 6.0, None, robot_speed_mps=1.0, beams=beams)
    assert any(f != () for f in frames)


def test_once_a_tracks_topic_speaks_its_tracks_replace_the_lidar_trackers() -> None:
    b = ObservationBuilder()
    assert len(walk(b, 1.0, lambda t: (5.0, 0.5))[-1]) == 1  # the tracker's standing person
    people = {"header": {"stamp": stamp(101.0), "frame_id": "odom"},
              "people": [{"name": "anna", "position": {"x": 2.0, "y": -0.5, "z": 0.0},
                          "velocity": {"x": 0.0, "y": 0.0, "z": 0.0}, "reliability": 1.0,
                          "tagnames": [], "tags": []}]}
    b.add_people(parse_people(people, "people_msgs/People"))
    b.add_odom(parse_odom(odom(101.0)))
    for k in range(3):  # the tracker's person is the topic's no more: its returns become map
        b.add_scan(parse_scan(scan(101.0 + 0.1 * k, [float(r) if math.isfinite(r) else None
                                                     for r in scan_ranges(0.0, 0.0, 0.0, 3.0, 720, [(5.0, 0.5)])])))
    obs = b.build(time_s=1.2)
    assert [(t.track_id, *t.position_W.tolist()) for t in obs.tracks] == [(1, 2.0, -0.5)]
    body = obs.laser_W[np.hypot(*(obs.laser_W - [5.0, 0.5]).T) < 0.3]
    row, col = obs.grid.world_to_cell(body)
    assert len(body) >= 10 and obs.static_occupied[row, col].all()


def test_a_clock_jump_starts_the_lidar_tracker_afresh() -> None:
    b = ObservationBuilder()
    walk(b, 1.0, lambda t: (6.0 - t, 0.5))
    b.discontinuity()  # what the backend does on a stamp going back
    assert b.tracks(0.0) == () and isinstance(b.people_source, TrackerPeople)
    assert b.people_source.perception.tracker.confirmed_count == 0
    frames = []
    for k in range(10):  # stamps 50 s earlier than before: a walker at 1 m/s again, tracked as one
        t = 50.0 + 0.1 * k
        b.add_odom(parse_odom(odom(t)))
        ranges = scan_ranges(0.0, 0.0, 0.0, 3.0, 720, [(4.0 - 0.1 * k, -0.5)])
        b.add_scan(parse_scan(scan(t, [float(r) if math.isfinite(r) else None for r in ranges])))
        frames.append(b.build().tracks)
    (last,) = frames[-1]
    assert [len(f) for f in frames] == [0, 0] + [1] * 8
    assert last.velocity_W == pytest.approx([-1.0, 0.0], abs=0.1)
