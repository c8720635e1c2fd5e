"""``peekpass replan-rosbag``: the planner on bags written directly with ``rosbags`` (``tests/app/ros/bags.py``).

A plain hallway bag, one with a gap (no messages for a second), one with
scans whose stamps are out of order, bags with ``people_msgs/People`` or
a ``PoseArray`` of people, and bags with no people topic whose scans see a
walker: the lidar tracker finds them (``--people none``: nobody), and a
walker the tracker misses stays an obstacle and a fail-safe source. Each tick sees only what was
logged up to it: the ticks of a bag cut short equal the first ticks of the
whole bag.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from app.cli import main
from app.ros.replan import HOLD, replan_rosbag
from drivers.ros.people import ROS_DETECTOR, TrackerPeople
from perception import FaultParams, PerceptionConfig
from planner.config import PlannerParams
from planner.failsafe import FailsafeLimits, travel_time_field
from planner.mapping import build_costmap, map_bounds, unexplained_laser
from recording import channels as topics
from recording.reader import read_recording
from tests.app.ros.bags import BagSpec, walker_xy, write_hallway_bag


def json_lines(capsys: pytest.CaptureFixture[str]) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_json_prints_one_line_per_tick_then_a_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0))
    assert main(["replan-rosbag", str(bag), "--planner", "peek", "--json"]) == 0
    lines = json_lines(capsys)
    ticks, summary = lines[:-1], lines[-1]
    assert len(ticks) == 19  # 10 Hz over the 1.95 s between the first and the last message
    assert [t["t"] for t in ticks] == pytest.approx([0.1 * k for k in range(1, 20)])
    assert all(set(t) == {"t", "v", "omega", "label", "tracks"} for t in ticks)
    assert all(t["label"] != HOLD and t["tracks"] == [] for t in ticks)
    assert all(t["v"] >= 0.0 for t in ticks) and any(t["v"] > 0.0 for t in ticks)
    assert summary["summary"] is True and summary["ticks"] == 19 and summary["held_ticks"] == 0
    assert (summary["scans"], summary["odoms"], summary["out_of_order"], summary["gaps"]) == (20, 40, 0, [])
    assert summary["goal"] == pytest.approx([0.975, 0.0])  # where the odometry ends


def test_a_gap_holds_the_ticks_inside_it(tmp_path: Path) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=3.0, gap=(1.0, 2.0)))
    ticks, summary = replan_rosbag(bag, "peek", goal=(5.0, 0.0))
    held = [round(t.t_s, 3) for t in ticks if t.label == HOLD]
    # last messages at 0.95 s: stale (> 0.5 s) from 1.5 s until the first message at 2.0 s
    assert held == [1.5, 1.6, 1.7, 1.8, 1.9]
    assert all(t.v_mps == 0.0 and t.omega_radps == 0.0 and "stale" in t.reason
               for t in ticks if t.label == HOLD)
    assert summary.held_ticks == 5 and summary.gaps == [[0.9, 2.0]]
    assert all(t.label != HOLD for t in ticks if t.t_s > 2.0)


def test_out_of_order_scans_are_dropped_and_counted(tmp_path: Path) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0, swap_scans=(4, 9)))
    ticks, summary = replan_rosbag(bag, "peek", goal=(5.0, 0.0))
    assert summary.out_of_order == 2 and summary.scans == 18
    assert summary.held_ticks == 0 and len(ticks) == 19


def test_ticks_are_causal(tmp_path: Path) -> None:
    whole = write_hallway_bag(tmp_path / "whole", BagSpec(seconds=3.0, people="people_msgs/People"))
    short = write_hallway_bag(tmp_path / "short", BagSpec(seconds=1.5, people="people_msgs/People"))
    a, _ = replan_rosbag(whole, "peek", people_topic="/people", goal=(5.0, 0.0))
    b, _ = replan_rosbag(short, "peek", people_topic="/people", goal=(5.0, 0.0))
    assert len(b) == 14
    assert [t.as_dict() for t in a[: len(b)]] == [t.as_dict() for t in b]


@pytest.mark.parametrize("kind", ["people_msgs/People", "geometry_msgs/PoseArray"])
def test_person_tracks_from_the_bag_in_the_odometry_frame(tmp_path: Path, kind: str) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0, people=kind))
    with Reader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections}["/people"] == "/".join(
            [kind.split("/")[0], "msg", kind.split("/")[1]])
    ticks, summary = replan_rosbag(bag, "peek", people_topic="/people", goal=(5.0, 0.0))
    assert summary.people == 20
    late = ticks[-1].as_dict()["tracks"]
    assert [t["id"] for t in late] == [1]
    (walker,) = late
    assert (walker["x"], walker["y"]) == pytest.approx((6.0 - 1.9, 0.5))
    assert (walker["vx"], walker["vy"]) == pytest.approx((-1.0, 0.0), abs=1e-6)
    assert {t.as_dict()["tracks"][0]["id"] for t in ticks[2:]} == {1}  # one id all along


def test_missing_topics_and_unknown_planners_are_usage_errors(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=1.0))
    assert main(["replan-rosbag", str(bag), "--planner", "peek", "--scan-topic", "/front/scan"]) == 2
    assert "needs /front/scan of type sensor_msgs/msg/LaserScan" in capsys.readouterr().err
    assert main(["replan-rosbag", str(bag), "--planner", "warp"]) == 2
    assert main(["replan-rosbag", str(tmp_path / "none"), "--planner", "peek"]) == 2


def test_record_writes_a_recording_the_dashboard_replays(tmp_path: Path) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0, gap=(0.5, 1.2)))
    out = tmp_path / "replan.mcap"
    assert main(["replan-rosbag", str(bag), "--planner", "peek", "--goal", "4,0", "--record", str(out)]) == 0
    rec = read_recording(out)
    assert not rec.truncated and rec.ticks == 19
    assert rec.count(topics.FRAME.name) == 19
    assert rec.count(topics.OBSERVATION.name) == 19 - 2  # two ticks held (no observation)
    assert rec.metadata["source"] == "replan-rosbag" and rec.metadata["planner"] == "peek"
    from fastapi.testclient import TestClient

    from app.web.replay import FILE_ID, create_replay_app

    with TestClient(create_replay_app(out)) as client:  # what `peekpass replay OUT.mcap` serves
        summary = client.get(f"/api/replay/{FILE_ID}").json()
        assert summary["ticks"] == 19 and summary["metadata"]["scenario"] == "rosbag:bag"
        held = client.get(f"/api/replay/{FILE_ID}/ticks/9").json()  # t = 1.0 s: stale since 0.95 s
        assert held["frame"]["drive"] == "fault" and held["frame"]["maneuver"] == "STOP"
        moving = client.get(f"/api/replay/{FILE_ID}/ticks/18").json()
        assert moving["frame"]["robot"]["x"] > 0.5 and moving["grid"]["type"] == "grid"


def test_people_from_the_lidar_tracker_when_the_bag_has_no_people_topic(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=3.0, walker_in_scans=True))
    with Reader(bag) as reader:
        assert sorted(c.topic for c in reader.connections) == ["/odom", "/scan"]
    assert main(["replan-rosbag", str(bag), "--planner", "peek", "--json"]) == 0
    lines = json_lines(capsys)
    ticks, summary = lines[:-1], lines[-1]
    assert (summary["people_source"], summary["people"], summary["scans"]) == ("tracker", 0, 30)
    # 6 m away at first, the walker shows one return at 2 degree beams: detected from the scan at
    # 0.1 s, confirmed on its third hit (0.3 s), then one id to the end of the bag
    assert [bool(t["tracks"]) for t in ticks] == [False, False] + [True] * 27
    assert {tr["id"] for t in ticks for tr in t["tracks"]} == {1}
    for t in ticks[8:]:  # the filter has settled (0.9 s on)
        (walker,) = t["tracks"]
        assert (walker["x"], walker["y"]) == pytest.approx(walker_xy(t["t"]), abs=0.05)
        assert (walker["vx"], walker["vy"]) == pytest.approx((-1.0, 0.0), abs=0.1)


def test_people_none_tracks_nobody(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0, walker_in_scans=True))
    assert main(["replan-rosbag", str(bag), "--planner", "peek", "--people", "none", "--json"]) == 0
    lines = json_lines(capsys)
    assert len(lines) == 20 and all(t["tracks"] == [] for t in lines[:-1])
    assert lines[-1]["people_source"] == "none"


def test_a_walker_the_tracker_misses_stays_an_obstacle_and_a_failsafe_source(tmp_path: Path) -> None:
    bag = write_hallway_bag(tmp_path / "bag", BagSpec(seconds=2.0, walker_in_scans=True))
    blind = TrackerPeople(PerceptionConfig(mode="tracker", faults=FaultParams(1.0, 0.0, 0.0, 0.0),
                                           detector=ROS_DETECTOR))  # every detection dropped
    missed, _ = replan_rosbag(bag, "peek", people=blind, goal=(5.0, 0.0))
    tracked, _ = replan_rosbag(bag, "peek", goal=(5.0, 0.0))
    for ticks, expect_tracks in ((missed, False), (tracked, True)):
        obs = ticks[-1].obs
        assert obs is not None and bool(obs.tracks) is expect_tracks
        body = np.asarray(walker_xy(ticks[-1].t_s))
        near = obs.laser_W[np.hypot(*(obs.laser_W - body).T) < 0.3]
        assert len(near) >= 3  # the walker's returns are in the scan either way
        unexplained = unexplained_laser(obs, 0.25)
        on_body = np.hypot(*(unexplained - body).T) < 0.3
        if expect_tracks:
            assert not on_body.any()  # the track explains them: a person, predicted as one
        else:
            assert on_body.sum() == len(near)  # no track: each return is an obstacle ...
            cost = build_costmap(obs, map_bounds(obs.grid), obs.grid.resolution_m, 0.3, 0.5)
            row, col = cost.grid.world_to_cell(near)
            assert bool(cost.occupied[row, col].all())  # ... never free space
        # and for the fail-safe the missed walker's body is unseen space: a source of a hidden person
        field = travel_time_field(obs, FailsafeLimits.from_params(PlannerParams(), 1.5, 0.3))
        row, col = np.nonzero(field.sources)
        res = field.grid.resolution_m
        sources = np.stack([field.grid.origin_x_m + (col + 0.5) * res, field.grid.origin_y_m + (row + 0.5) * res], 1)
        nearest = float(np.hypot(*(sources - body).T).min())
        assert nearest > 1.0 if expect_tracks else nearest < 0.2
