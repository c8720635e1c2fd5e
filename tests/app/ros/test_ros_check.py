"""``peekpass ros-check``: against the test rosbridge server, its topics listed with rates."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator

import pytest

from app.cli import main
from tests.drivers.conftest import wait_until
from tests.drivers.fake_rosbridge import FakeRobot, FakeRosbridge


@pytest.fixture
def bridge() -> Iterator[FakeRosbridge]:
    with FakeRosbridge() as server:
        yield server


def test_lists_every_topic_with_its_type_and_rate(bridge: FakeRosbridge, capsys: pytest.CaptureFixture[str]) -> None:
    bridge.advertise("/map", "nav_msgs/msg/OccupancyGrid")  # advertised, silent
    with FakeRobot(bridge, scan_hz=10.0, odom_hz=20.0):
        code = main(["ros-check", "--rosbridge", bridge.url, "--duration", "1.5", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["connected"] and report["missing"] == []
    rows = {t["topic"]: t for t in report["topics"]}
    assert sorted(rows) == ["/map", "/odom", "/scan"]
    assert rows["/scan"]["type"] == "sensor_msgs/msg/LaserScan" and rows["/map"]["messages"] == 0
    # both publishers were heard and each row carries its rate (its value is the command's
    # measurement, not this test's: a loaded machine slows the fake robot's publishers)
    assert rows["/scan"]["messages"] >= 1 and rows["/odom"]["messages"] >= 1
    assert all(isinstance(rows[t]["rate_hz"], float) and math.isfinite(rows[t]["rate_hz"]) for t in ("/odom", "/scan"))
    assert ("call_service", "/rosapi/topics") in bridge.ops
    wait_until(lambda: ("unsubscribe", "/scan") in bridge.ops, timeout_s=5.0)


def test_a_silent_odometry_topic_fails_the_check(bridge: FakeRosbridge, capsys: pytest.CaptureFixture[str]) -> None:
    with FakeRobot(bridge) as robot:
        robot.paused.add("/odom")
        code = main(["ros-check", "--rosbridge", bridge.url, "--duration", "0.5"])
    captured = capsys.readouterr()
    assert code == 1 and "connected; 2 topics" in captured.out
    assert "no messages on /odom" in captured.err


def test_no_rosbridge_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros-check", "--rosbridge", "ws://127.0.0.1:1", "--timeout", "1"]) == 2
    assert "cannot reach rosbridge" in capsys.readouterr().err
    assert main(["ros-check", "--rosbridge", "http://robot"]) == 2
