"""Robot bags written directly with ``rosbags`` (not by peekpass' exporter), for replan-rosbag tests.

``write_hallway_bag`` drives a base down a straight hallway (walls at
``y = +-width/2`` of its odometry frame) at constant speed, logging
``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry`` (and, when asked,
``people_msgs/People`` or a ``geometry_msgs/PoseArray`` of one walker; the
scans see that walker's body when asked), with optional faults: a gap with no
messages at all, and scans whose header stamps are out of order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from app.ros.bag import header, to_ros, typestore, yaw_quaternion
from tests.drivers.fake_rosbridge import scan_ranges

T0_NS = 1_700_000_000_000_000_000


@dataclass(frozen=True)
class BagSpec:
    """What ``write_hallway_bag`` writes.

    Attributes:
        seconds: bag length [s]; ``scan_hz``, ``odom_hz``: rates [Hz]; ``speed_mps``: the base's speed.
        width_m: hallway width [m]; ``gap``: ``(from, to)`` [s] with no messages, or None.
        swap_scans: indices of scans whose stamp is swapped with the next one's (out of order).
        people: ``None``, ``"people_msgs/People"`` or ``"geometry_msgs/PoseArray"``: one walker
            coming the other way at 1 m/s along y = 0.5.
        walker_in_scans: the scans see that walker's body (radius 0.25 m), whether or not a
            people topic is written.
        beams: laser beams over 360 degrees.
    """

    seconds: float = 3.0
    scan_hz: float = 10.0
    odom_hz: float = 20.0
    speed_mps: float = 0.5
    width_m: float = 3.0
    gap: tuple[float, float] | None = None
    swap_scans: tuple[int, ...] = ()
    people: str | None = None
    walker_in_scans: bool = False
    beams: int = 180


def walker_xy(t_s: float) -> tuple[float, float]:
    """Where the bag's walker is at ``t_s`` seconds into the bag (odometry frame) [m]."""
    return (6.0 - 1.0 * t_s, 0.5)


def write_hallway_bag(path: Path, spec: BagSpec = BagSpec()) -> Path:
    """Write the bag folder ``path`` (must not exist); returns it."""
    store = typestore("humble")
    writer = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    types = {"/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry"}
    if spec.people == "people_msgs/People":
        types["/people"] = "people_msgs/msg/People"
    elif spec.people == "geometry_msgs/PoseArray":
        types["/people"] = "geometry_msgs/msg/PoseArray"
    conns = {t: writer.add_connection(t, k, typestore=store) for t, k in types.items()}
    events: list[tuple[int, str, int]] = []
    for topic, hz in (("/odom", spec.odom_hz), ("/scan", spec.scan_hz), ("/people", spec.scan_hz)):
        if topic not in types:
            continue
        for k in range(int(spec.seconds * hz)):
            t = k / hz
            if spec.gap is not None and spec.gap[0] <= t < spec.gap[1]:
                continue
            events.append((T0_NS + int(round(t * 1e9)), topic, k))
    events.sort()
    scan_stamps = [t for t, topic, _ in events if topic == "/scan"]
    for i in spec.swap_scans:
        scan_stamps[i], scan_stamps[i + 1] = scan_stamps[i + 1], scan_stamps[i]
    scan_index = 0
    for t_ns, topic, _ in events:
        t = (t_ns - T0_NS) * 1e-9
        x = spec.speed_mps * t
        if topic == "/odom":
            data = {"header": header(t_ns, "odom"), "child_frame_id": "base_link",
                    "pose": {"pose": {"position": {"x": x}, "orientation": yaw_quaternion(0.0)}},
                    "twist": {"twist": {"linear": {"x": spec.speed_mps}}}}
        elif topic == "/scan":
            stamp = scan_stamps[scan_index]
            scan_index += 1
            inc = 2 * math.pi / spec.beams
            bodies = [walker_xy(t)] if spec.walker_in_scans else []
            data = {"header": header(stamp, "laser"), "angle_min": -math.pi, "angle_max": math.pi - inc,
                    "angle_increment": inc, "range_min": 0.05, "range_max": 10.0,
                    "ranges": scan_ranges(x, 0.0, 0.0, spec.width_m, spec.beams, bodies).astype(np.float32)}
        else:
            px = walker_xy(t)[0]
            if spec.people == "people_msgs/People":
                data = {"header": header(t_ns, "odom"),
                        "people": [{"name": "walker-7", "position": {"x": px, "y": 0.5},
                                    "velocity": {"x": -1.0}, "reliability": 1.0}]}
            else:
                data = {"header": header(t_ns, "odom"),
                        "poses": [{"position": {"x": px, "y": 0.5}, "orientation": {"w": 1.0}}]}
        writer.write(conns[topic], t_ns, store.serialize_cdr(to_ros(store, types[topic], data), types[topic]))
    writer.close()
    return path
