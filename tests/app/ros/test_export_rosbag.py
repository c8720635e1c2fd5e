"""``peekpass export-rosbag``: a recording as a rosbag2 (MCAP), read back by two independent readers.

``rosbags``' reader (with its typestore) and ``mcap-ros2-support``'s decoder
(which parses the message definitions stored in the file) must both decode
every message; the poses, scans, commands, plans and markers must be the
recording's, tick by tick.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from app.cli import main
from app.ros.bag import typestore
from app.ros.export import NAMESPACES, TYPES, export_rosbag
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import read_recording

EXPECTED_TYPES = TYPES | {"/cmd_vel": "geometry_msgs/msg/Twist"}


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    hook = EpisodeRecorder(path)
    try:
        result = run_episode("hallway-25", "peek", seed=0, max_time_s=2.0, on_tick=hook)
    finally:
        hook.close()
    return path, int(result.metrics["ticks"])


@pytest.fixture(scope="module")
def bag(recording: tuple[Path, int], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bag") / "run_bag"
    export_rosbag(recording[0], out)
    return out


def read_rosbags(bag: Path, distro: str = "humble") -> dict[str, list[tuple[int, Any]]]:
    store = typestore(distro)
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(bag) as reader:
        assert reader.connections and {c.msgtype for c in reader.connections}
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def read_mcap_ros2(bag: Path) -> dict[str, list[Any]]:
    (mcap_file,) = bag.glob("*.mcap")
    out: dict[str, list[Any]] = {}
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "ros2msg"
            out.setdefault(channel.topic, []).append(decoded)
    return out


def test_every_topic_with_its_type_and_one_message_per_tick(recording: tuple[Path, int], bag: Path) -> None:
    _, ticks = recording
    with Reader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == EXPECTED_TYPES
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ("/tf", "/odom", "/scan", "/cmd_vel", "/plan", "/peekpass/markers"):
        assert counts[topic] == ticks, topic
    assert counts["/tf_static"] == 1 and 1 <= counts["/costmap"] <= ticks
    assert (bag / "metadata.yaml").is_file()


def test_both_readers_decode_the_same_messages(bag: Path) -> None:
    a, b = read_rosbags(bag), read_mcap_ros2(bag)
    assert {t: len(v) for t, v in a.items()} == {t: len(v) for t, v in b.items()}
    for (_, x), y in zip(a["/odom"], b["/odom"], strict=True):
        assert (x.pose.pose.position.x, x.pose.pose.position.y) == (y.pose.pose.position.x, y.pose.pose.position.y)
    for (_, x), y in zip(a["/peekpass/markers"], b["/peekpass/markers"], strict=True):
        assert [(m.ns, m.id, m.type) for m in x.markers] == [(m.ns, m.id, m.type) for m in y.markers]
    (_, grid), = a["/costmap"][:1]
    first = b["/costmap"][0]
    assert (grid.info.width, grid.info.height) == (first.info.width, first.info.height)
    assert bytes(np.asarray(grid.data, dtype=np.int8).tobytes()) == bytes(np.asarray(first.data, dtype=np.int8))


def test_poses_scans_and_commands_are_the_recordings(recording: tuple[Path, int], bag: Path) -> None:
    rec = read_recording(recording[0])
    observations = rec.json(topics.OBSERVATION.name)
    plans = {p["seq"]: p for p in rec.json(topics.PLAN.name)}
    msgs = read_rosbags(bag)
    log_times = [t for t, _ in rec.messages[topics.OBSERVATION.name]]
    for obs, t_ns, (t_odom, odom), (_, tf), (_, scan), (_, cmd) in zip(
            observations, log_times, msgs["/odom"], msgs["/tf"], msgs["/scan"], msgs["/cmd_vel"], strict=True):
        r = obs["robot"]
        assert t_odom == t_ns and odom.header.stamp.sec * 10**9 + odom.header.stamp.nanosec == t_ns
        assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (r["x_m"], r["y_m"])
        q = odom.pose.pose.orientation
        assert math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z) == pytest.approx(r["theta_rad"], abs=1e-12)
        assert (odom.twist.twist.linear.x, odom.twist.twist.angular.z) == (r["v_mps"], r["omega_radps"])
        (transform,) = tf.transforms
        assert (transform.header.frame_id, transform.child_frame_id) == ("odom", "base_link")
        assert transform.transform.translation.x == r["x_m"]
        assert scan.header.frame_id == "laser" and len(scan.ranges) == 360
        assert np.isfinite(scan.ranges).sum() > 0
        command = plans[obs["seq"]]["command"]  # a headless run has no governor
        assert (cmd.linear.x, cmd.angular.z) == (command["v_mps"], command["omega_radps"])
    (_, static), = msgs["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [("base_link", "laser")]


def test_markers_hold_tracked_predicted_and_hypothetical_humans(recording: tuple[Path, int], bag: Path) -> None:
    rec = read_recording(recording[0])
    observations = rec.json(topics.OBSERVATION.name)
    msgs = read_rosbags(bag)
    seen = set()
    for obs, (_, array) in zip(observations, msgs["/peekpass/markers"], strict=True):
        assert array.markers[0].action == 3  # DELETEALL: each tick replaces the last
        by_ns: dict[str, list[Any]] = {}
        for m in array.markers[1:]:
            by_ns.setdefault(m.ns, []).append(m)
        tracked = by_ns.get("tracked", [])
        assert sorted(m.id for m in tracked) == sorted(t["track_id"] for t in obs["tracks"])
        for m in tracked:
            track = next(t for t in obs["tracks"] if t["track_id"] == m.id)
            assert (m.pose.position.x, m.pose.position.y) == tuple(track["position_W"])
        assert all(m.type == 4 and len(m.points) >= 2 for ns in ("predicted", "hypothetical")
                   for m in by_ns.get(ns, []))
        seen |= set(by_ns)
    assert seen == set(NAMESPACES)
    paths = msgs["/plan"]
    assert any(len(p.poses) > 2 for _, p in paths) and all(p.header.frame_id == "odom" for _, p in paths)


def test_jazzy_stamps_cmd_vel_and_an_existing_folder_is_refused(recording: tuple[Path, int], tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "jazzy"
    assert main(["export-rosbag", str(recording[0]), str(out), "--distro", "jazzy"]) == 0
    assert "/cmd_vel" in capsys.readouterr().out
    msgs = read_rosbags(out, "jazzy")
    _, cmd = msgs["/cmd_vel"][0]
    assert cmd.header.frame_id == "base_link" and hasattr(cmd, "twist")
    assert main(["export-rosbag", str(recording[0]), str(out)]) == 2
    assert "exists already" in capsys.readouterr().err


def test_run_rosbag_writes_a_bag_of_the_episode(tmp_path: Path) -> None:
    out = tmp_path / "bag"
    code = main(["run", "--scenario", "hallway-25", "--planner", "peek", "--max-time", "0.5", "--rosbag", str(out)])
    assert code in (0, 1)
    with Reader(out) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/odom"] == counts["/cmd_vel"] == 5
