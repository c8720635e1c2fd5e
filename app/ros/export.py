"""``peekpass export-rosbag RUN.mcap OUT_DIR``: a peekpass recording as a ROS 2 bag (rosbag2, MCAP).

Reads a recording (``recording.reader``: the planner's observations, the
plans, the governor's decisions, the dashboard frames and grids) and writes
with ``rosbags`` a rosbag2 folder whose messages use the Humble or Jazzy
definitions, so RViz, Foxglove and ``ros2 bag`` read it:

======================  =================================  ==========================================
topic                   type                               from
======================  =================================  ==========================================
``/tf``                 ``tf2_msgs/TFMessage``             robot pose, ``odom`` -> ``base_link``
``/tf_static``          ``tf2_msgs/TFMessage``             ``base_link`` -> ``laser`` (identity), once
``/odom``               ``nav_msgs/Odometry``              robot pose and twist
``/scan``               ``sensor_msgs/LaserScan``          the lidar hits, 1 degree bins in ``laser``
``/cmd_vel``            ``geometry_msgs/Twist`` (Jazzy:    the governed command (the planner's on a
                        ``TwistStamped``)                  headless run, which has no governor)
``/costmap``            ``nav_msgs/OccupancyGrid``         the planner's costmap (p_coll^0 x 100,
                                                           100 where occupied), when it changes
``/plan``               ``nav_msgs/Path``                  the chosen trajectory
``/peekpass/markers``   ``visualization_msgs/MarkerArray`` namespaces ``tracked`` (the humans seen),
                                                           ``predicted`` (their sampled futures) and
                                                           ``hypothetical`` (Psi rollouts)
======================  =================================  ==========================================

The peekpass world frame ``W`` is written as ``odom``. Message times are the
recording's log times (header stamps equal them). ``/people`` is the input
topic of the ``ros`` backend, so the export does not reuse it.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from app.ros.bag import header, points, to_ros, typestore, yaw_quaternion
from experiments.errors import UsageError
from recording import channels as topics
from recording.convert import decode_grid_png, unpack_laser
from recording.reader import Recording, read_recording, static_maps

ODOM, BASE, LASER = "odom", "base_link", "laser"
#: lidar bins over a full turn, and the range written as the sensor's maximum [m]
SCAN_BINS = 360
SCAN_RANGE_MAX_M = 30.0
#: drawn height of a person [m]
BODY_HEIGHT_M = 1.7

TF = "tf2_msgs/msg/TFMessage"
TYPES: dict[str, str] = {
    "/tf": TF, "/tf_static": TF, "/odom": "nav_msgs/msg/Odometry", "/scan": "sensor_msgs/msg/LaserScan",
    "/costmap": "nav_msgs/msg/OccupancyGrid", "/plan": "nav_msgs/msg/Path",
    "/peekpass/markers": "visualization_msgs/msg/MarkerArray",
}
#: marker namespaces of ``/peekpass/markers``
NAMESPACES = ("tracked", "predicted", "hypothetical")


def cmd_vel_type(distro: str) -> str:
    """``/cmd_vel``'s type in an export: Jazzy's Nav2 takes ``TwistStamped``, Humble's ``Twist``."""
    return "geometry_msgs/msg/TwistStamped" if distro == "jazzy" else "geometry_msgs/msg/Twist"


@dataclass
class ExportReport:
    """What an export wrote: messages per topic, ticks, and whether the recording was truncated."""

    out_dir: str
    distro: str
    ticks: int = 0
    truncated: bool = False
    counts: dict[str, int] = field(default_factory=dict)


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _transform(t_ns: int, parent: str, child: str, x: float, y: float, yaw: float) -> dict[str, Any]:
    return {"header": header(t_ns, parent), "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": yaw_quaternion(yaw)}}


def scan_dict(obs: dict[str, Any], laser_W: np.ndarray, t_ns: int) -> dict[str, Any]:
    """The lidar hits as a ``LaserScan`` in ``laser`` (nearest hit per 1 degree bin, inf for none)."""
    r = obs["robot"]
    pts = np.asarray(laser_W, dtype=float).reshape(-1, 2) - np.array([r["x_m"], r["y_m"]])
    ranges = np.full(SCAN_BINS, np.inf, dtype=np.float32)
    if len(pts):
        ang = np.mod(np.arctan2(pts[:, 1], pts[:, 0]) - r["theta_rad"] + math.pi, 2 * math.pi)
        idx = np.minimum((ang / (2 * math.pi) * SCAN_BINS).astype(int), SCAN_BINS - 1)
        np.minimum.at(ranges, idx, np.hypot(pts[:, 0], pts[:, 1]).astype(np.float32))
    step = 2 * math.pi / SCAN_BINS
    return {"header": header(t_ns, LASER), "angle_min": -math.pi, "angle_max": math.pi - step,
            "angle_increment": step, "range_min": 0.0, "range_max": SCAN_RANGE_MAX_M, "ranges": ranges}


def odom_dict(obs: dict[str, Any], t_ns: int) -> dict[str, Any]:
    r = obs["robot"]
    return {"header": header(t_ns, ODOM), "child_frame_id": BASE,
            "pose": {"pose": {"position": {"x": r["x_m"], "y": r["y_m"]},
                              "orientation": yaw_quaternion(r["theta_rad"])}},
            "twist": {"twist": {"linear": {"x": r["v_mps"]}, "angular": {"z": r["omega_radps"]}}}}


def path_dict(xy: np.ndarray, t_ns: int) -> dict[str, Any]:
    """A ``nav_msgs/Path`` through ``xy`` ``(K, 2)`` [m], each pose facing the next point."""
    poses = []
    for i, (x, y) in enumerate(xy):
        j = min(i + 1, len(xy) - 1)
        k = j - 1 if j == i else i
        yaw = math.atan2(xy[j][1] - xy[k][1], xy[j][0] - xy[k][0]) if j != k else 0.0
        poses.append({"header": header(t_ns, ODOM),
                      "pose": {"position": {"x": float(x), "y": float(y)}, "orientation": yaw_quaternion(yaw)}})
    return {"header": header(t_ns, ODOM), "poses": poses}


def _strip(store: Any, ns: str, marker_id: int, xy: np.ndarray, color: dict[str, float],
           t_ns: int) -> dict[str, Any]:
    return {"header": header(t_ns, ODOM), "ns": ns, "id": marker_id, "type": 4, "action": 0,
            "pose": {"orientation": {"w": 1.0}}, "scale": {"x": 0.03}, "color": color,
            "points": points(store, xy)}


def markers_dict(store: Any, obs: dict[str, Any], frame: dict[str, Any] | None, t_ns: int) -> dict[str, Any]:
    """This tick's humans: a DELETEALL, then ``tracked`` cylinders, ``predicted`` and ``hypothetical`` lines."""
    markers: list[dict[str, Any]] = [{"header": header(t_ns, ODOM), "action": 3}]
    for track in obs["tracks"]:
        x, y = track["position_W"]
        d = 2.0 * float(track["radius_m"])
        markers.append({"header": header(t_ns, ODOM), "ns": "tracked", "id": int(track["track_id"]), "type": 3,
                        "action": 0, "pose": {"position": {"x": x, "y": y, "z": BODY_HEIGHT_M / 2},
                                              "orientation": {"w": 1.0}},
                        "scale": {"x": d, "y": d, "z": BODY_HEIGHT_M}, "color": _color(0.95, 0.61, 0.07)})
    if frame is not None:
        pred = np.asarray(frame.get("predicted_cm") or [], dtype=float) / 100.0
        if pred.size:
            lines = pred.reshape(-1, pred.shape[-2], 2)
            markers += [_strip(store, "predicted", i, line, _color(0.61, 0.35, 0.71, 0.6), t_ns)
                        for i, line in enumerate(lines)]
        psi = np.asarray(frame.get("psi_cm") or [], dtype=float) / 100.0
        if psi.size:
            lines = psi.reshape(-1, psi.shape[-2], 2)
            markers += [_strip(store, "hypothetical", i, line, _color(0.09, 0.63, 0.52, 0.6), t_ns)
                        for i, line in enumerate(lines)]
    return {"markers": markers}


def costmap_dict(grid_message: bytes, t_ns: int) -> dict[str, Any]:
    """The dashboard grid message as an ``OccupancyGrid``: cost x 100 / 255, 100 where occupied."""
    msg, rgb = decode_grid_png(grid_message)
    cost = np.rint(rgb[..., 0].astype(float) * 100.0 / 255.0).astype(np.int8)
    cost[rgb[..., 2] > 0] = 100
    res = float(msg["resolution"])
    return {"header": header(t_ns, ODOM),
            "info": {"map_load_time": header(t_ns, ODOM)["stamp"], "resolution": res,
                     "width": int(msg["cols"]), "height": int(msg["rows"]),
                     "origin": {"position": {"x": float(msg["origin"][0]), "y": float(msg["origin"][1])},
                                "orientation": {"w": 1.0}}},
            "data": cost.reshape(-1)}


def _twist(command: dict[str, float], stamped: bool, t_ns: int) -> dict[str, Any]:
    twist = {"linear": {"x": float(command["v_mps"])}, "angular": {"z": float(command["omega_radps"])}}
    return {"header": header(t_ns, BASE), "twist": twist} if stamped else twist


def _by_seq(rec: Recording, topic: str) -> dict[int, Any]:
    return {int(m["seq"]): m for m in rec.json(topic)}


def export_rosbag(run: str | Path, out_dir: str | Path, distro: str = "humble") -> ExportReport:
    """Write the recording ``run`` as a rosbag2 (MCAP storage) in ``out_dir`` (which must not exist).

    Raises:
        OSError, ValueError: the recording cannot be read; ``rosbags.rosbag2.WriterError``:
        ``out_dir`` exists; ValueError: an unknown distribution.
    """

    store = typestore(distro)
    rec = read_recording(run)
    report = ExportReport(out_dir=str(out_dir), distro=distro, truncated=rec.truncated)
    maps = static_maps(rec)
    frames = _by_seq(rec, topics.FRAME.name)
    governor = _by_seq(rec, topics.GOVERNOR.name)
    plans = _by_seq(rec, topics.PLAN.name)
    observations = [(t, obs) for (t, _), obs in zip(rec.messages.get(topics.OBSERVATION.name, []),
                                                     rec.json(topics.OBSERVATION.name), strict=True)]
    grids = rec.messages.get(topics.GRID.name, [])
    twist = cmd_vel_type(distro)
    types = TYPES | {"/cmd_vel": twist}
    writer = Writer(Path(out_dir), version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conns = {name: writer.add_connection(name, kind, typestore=store) for name, kind in types.items()}

        def write(topic: str, t_ns: int, data: dict[str, Any]) -> None:
            msg = to_ros(store, types[topic], data)
            writer.write(conns[topic], t_ns, store.serialize_cdr(msg, types[topic]))
            report.counts[topic] = report.counts.get(topic, 0) + 1

        first = observations[0][0] if observations else (grids[0][0] if grids else 0)
        write("/tf_static", first, {"transforms": [_transform(first, BASE, LASER, 0.0, 0.0, 0.0)]})
        events = sorted([(t, 0, i) for i, (t, _) in enumerate(grids)]
                        + [(t, 1, i) for i, (t, _) in enumerate(observations)])
        for t_ns, kind, i in events:
            if kind == 0:
                write("/costmap", t_ns, costmap_dict(grids[i][1], t_ns))
                continue
            obs = observations[i][1]
            seq = int(obs["seq"])
            if int(obs["static_crc"]) not in maps or seq not in plans:
                continue  # a truncated file's last tick
            r = obs["robot"]
            report.ticks += 1
            write("/tf", t_ns, {"transforms": [_transform(t_ns, ODOM, BASE, r["x_m"], r["y_m"], r["theta_rad"])]})
            write("/odom", t_ns, odom_dict(obs, t_ns))
            write("/scan", t_ns, scan_dict(obs, unpack_laser(obs["laser_delta"]), t_ns))
            decision = governor.get(seq, {})
            command = decision.get("command") if decision.get("source") else None
            write("/cmd_vel", t_ns, _twist(command or plans[seq]["command"], twist.endswith("Stamped"), t_ns))
            frame = frames.get(seq)
            chosen = None if frame is None else frame.get("chosen")
            xy = np.asarray(chosen["xy_cm"], dtype=float).reshape(-1, 2) / 100.0 if chosen else np.zeros((0, 2))
            write("/plan", t_ns, path_dict(xy, t_ns))
            write("/peekpass/markers", t_ns, markers_dict(store, obs, frame, t_ns))
    finally:
        writer.close()
    return report


def cli_export(args: argparse.Namespace) -> int:
    """``peekpass export-rosbag``: write the bag and print what it holds."""
    from rosbags.rosbag2 import WriterError

    if not Path(args.run).is_file():
        raise UsageError(f"no such file: {args.run}")
    try:
        report = export_rosbag(args.run, args.out_dir, distro=args.distro)
    except WriterError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    note = " (the recording was truncated)" if report.truncated else ""
    print(f"peekpass export-rosbag: {report.ticks} ticks to {report.out_dir} (rosbag2, MCAP, "
          f"{report.distro}){note}", file=sys.stderr)
    for topic, count in sorted(report.counts.items()):
        print(f"  {topic:20s} {count:6d}  {(TYPES | {'/cmd_vel': cmd_vel_type(report.distro)})[topic]}")
    return 0
