"""ROS 2 messages in and out, as plain checked values.

Incoming messages arrive as rosbridge JSON (dicts with the ROS field names,
``header.stamp`` as ``{sec, nanosec}``) or, from a rosbag2, as ``rosbags``
objects; ``plain`` turns the latter into the same dicts, so one parser serves
the live link and ``peekpass replan-rosbag``. Every parser raises
``MessageError`` on a malformed or wrongly typed message (a missing field, a
non-numeric value, a frame that is not the configured one), which the caller
drops and counts: it never reaches the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass
from typing import Any

import numpy as np

from planner.state import Command, GridSpec

#: ``nav_msgs/OccupancyGrid`` cells at or above this are occupied (map_server's default 0.65)
OCCUPIED_THRESHOLD = 65


class MessageError(ValueError):
    """A message that is malformed, of the wrong type, or in the wrong frame."""


@dataclass(frozen=True)
class Scan:
    """One ``sensor_msgs/LaserScan``.

    Attributes:
        stamp_s: header stamp [s]; ``frame``: its frame id.
        angles_rad: ``(N,)`` beam angles in the laser frame [rad].
        ranges_m: ``(N,)`` ranges [m]; ``inf`` where the beam returned nothing.
        range_min_m, range_max_m: the sensor's valid range [m].
    """

    stamp_s: float
    frame: str
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    range_min_m: float
    range_max_m: float

    @property
    def hits(self) -> np.ndarray:
        """``(N,)`` bool: beams with a return inside the valid range."""
        r = self.ranges_m
        return np.isfinite(r) & (r >= self.range_min_m) & (r < self.range_max_m)


@dataclass(frozen=True)
class Odom:
    """One ``nav_msgs/Odometry``: the base's pose in the odometry frame and its twist.

    Attributes:
        stamp_s: header stamp [s].
        x_m, y_m, yaw_rad: pose [m, rad]; ``v_mps``, ``omega_radps``: body twist.
    """

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    v_mps: float
    omega_radps: float


@dataclass(frozen=True)
class Person:
    """One person of a tracks message, in the message's frame.

    Attributes:
        key: the tracker's id (``people_msgs/Person.name``), or None (a ``PoseArray``).
        x_m, y_m: position [m]; ``vx_mps``, ``vy_mps``: velocity (NaN when unknown).
    """

    key: str | None
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float


@dataclass(frozen=True)
class People:
    """One person-tracks message (``people_msgs/People`` or a ``geometry_msgs/PoseArray``)."""

    stamp_s: float
    frame: str
    people: tuple[Person, ...]


@dataclass(frozen=True)
class MapMsg:
    """One ``nav_msgs/OccupancyGrid``: ``occupied`` on ``grid`` (rows along y)."""

    stamp_s: float
    frame: str
    grid: GridSpec
    occupied: np.ndarray


def plain(msg: Any) -> Any:
    """A ``rosbags`` message (nested dataclasses, numpy arrays) as rosbridge-style dicts."""
    if is_dataclass(msg) and not isinstance(msg, type):
        return {f.name: plain(getattr(msg, f.name)) for f in fields(msg)}
    if isinstance(msg, list | tuple):
        return [plain(m) for m in msg]
    return msg


def _get(d: Any, *path: str) -> Any:
    for key in path:
        if not isinstance(d, dict) or key not in d:
            raise MessageError(f"missing field {'.'.join(path)}")
        d = d[key]
    return d


def _num(d: Any, *path: str) -> float:
    value = _get(d, *path)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MessageError(f"field {'.'.join(path)} is not a number: {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise MessageError(f"field {'.'.join(path)} is not finite: {value!r}")
    return out


def stamp_s(msg: Any) -> float:
    """The header stamp [s] (ROS 2 ``sec``/``nanosec``; ROS 1 ``secs``/``nsecs`` also read)."""
    stamp = _get(msg, "header", "stamp")
    if isinstance(stamp, dict) and "sec" in stamp:
        return _num(stamp, "sec") + 1e-9 * _num(stamp, "nanosec")
    if isinstance(stamp, dict) and "secs" in stamp:
        return _num(stamp, "secs") + 1e-9 * _num(stamp, "nsecs")
    raise MessageError("header.stamp has neither sec/nanosec nor secs/nsecs")


def _frame(msg: Any, expected: str | None, what: str = "header.frame_id") -> str:
    frame = _get(msg, "header", "frame_id") if what == "header.frame_id" else _get(msg, what)
    if not isinstance(frame, str):
        raise MessageError(f"{what} is not a string")
    if expected is not None and frame.lstrip("/") != expected.lstrip("/"):
        raise MessageError(f"{what} is {frame!r}, expected {expected!r}")
    return frame


def _ranges(values: Any) -> np.ndarray:
    if isinstance(values, np.ndarray):
        return values.astype(float, copy=True)
    if not isinstance(values, list):
        raise MessageError("ranges is not a list")
    out = np.empty(len(values))
    for i, v in enumerate(values):
        if v is None:  # rosbridge writes inf/NaN as null
            out[i] = math.inf
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out[i] = float(v)
        else:
            raise MessageError(f"ranges[{i}] is not a number: {v!r}")
    return out


def parse_scan(msg: Any, frame: str | None = None) -> Scan:
    """A ``sensor_msgs/LaserScan`` (``frame``: the laser frame it must be in, None: any).

    Raises: MessageError.
    """
    ranges = _ranges(_get(msg, "ranges"))
    ranges[~np.isfinite(ranges)] = math.inf
    a0, inc = _num(msg, "angle_min"), _num(msg, "angle_increment")
    r_min, r_max = _num(msg, "range_min"), _num(msg, "range_max")
    if len(ranges) == 0 or inc == 0.0 or not 0.0 <= r_min < r_max:
        raise MessageError("laser scan without beams, angle increment or a valid range")
    return Scan(
        stamp_s=stamp_s(msg), frame=_frame(msg, frame),
        angles_rad=a0 + inc * np.arange(len(ranges)), ranges_m=ranges,
        range_min_m=r_min, range_max_m=r_max,
    )


def yaw_of(q: Any) -> float:
    """Yaw [rad] of a ``geometry_msgs/Quaternion`` dict."""
    x, y, z, w = (_num(q, k) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def parse_odom(msg: Any, frame: str | None = None, child: str | None = None) -> Odom:
    """A ``nav_msgs/Odometry`` (``frame``/``child``: the frames it must name, None: any).

    Raises: MessageError.
    """
    pose = _get(msg, "pose", "pose")
    twist = _get(msg, "twist", "twist")
    _frame(msg, frame)
    _frame(msg, child, "child_frame_id")
    return Odom(
        stamp_s=stamp_s(msg), x_m=_num(pose, "position", "x"), y_m=_num(pose, "position", "y"),
        yaw_rad=yaw_of(_get(pose, "orientation")), v_mps=_num(twist, "linear", "x"),
        omega_radps=_num(twist, "angular", "z"),
    )


def parse_people(msg: Any, kind: str) -> People:
    """Person tracks: ``people_msgs/People`` or a ``geometry_msgs/PoseArray`` of people.

    Raises: MessageError.
    """
    out = []
    if kind == "people_msgs/People":
        items = _get(msg, "people")
        if not isinstance(items, list):
            raise MessageError("people is not a list")
        for p in items:
            name = _get(p, "name")
            out.append(Person(key=str(name), x_m=_num(p, "position", "x"), y_m=_num(p, "position", "y"),
                              vx_mps=_num(p, "velocity", "x"), vy_mps=_num(p, "velocity", "y")))
    else:
        items = _get(msg, "poses")
        if not isinstance(items, list):
            raise MessageError("poses is not a list")
        for p in items:
            out.append(Person(key=None, x_m=_num(p, "position", "x"), y_m=_num(p, "position", "y"),
                              vx_mps=math.nan, vy_mps=math.nan))
    return People(stamp_s=stamp_s(msg), frame=_frame(msg, None), people=tuple(out))


def parse_map(msg: Any, frame: str | None = None) -> MapMsg:
    """A ``nav_msgs/OccupancyGrid`` (axis-aligned; cells >= ``OCCUPIED_THRESHOLD`` occupied).

    Raises: MessageError (also for a rotated map origin).
    """
    info = _get(msg, "info")
    width, height, res = int(_num(info, "width")), int(_num(info, "height")), _num(info, "resolution")
    data = _get(msg, "data")
    cells = np.asarray(data, dtype=np.int16) if isinstance(data, list | np.ndarray) else None
    if cells is None or width <= 0 or height <= 0 or res <= 0 or cells.size != width * height:
        raise MessageError("occupancy grid whose data does not match width x height")
    if abs(yaw_of(_get(info, "origin", "orientation"))) > 1e-6:
        raise MessageError("occupancy grid with a rotated origin (only axis-aligned maps are read)")
    grid = GridSpec(origin_x_m=_num(info, "origin", "position", "x"),
                    origin_y_m=_num(info, "origin", "position", "y"),
                    resolution_m=res, rows=height, cols=width)
    return MapMsg(stamp_s=stamp_s(msg), frame=_frame(msg, frame), grid=grid,
                  occupied=cells.reshape(height, width) >= OCCUPIED_THRESHOLD)


def time_msg(t_s: float) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` dict for ``t_s`` [s] (>= 0)."""
    ns = max(0, int(round(t_s * 1e9)))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def twist_msg(command: Command, stamped: bool, frame: str = "base_link", t_s: float = 0.0) -> dict[str, Any]:
    """The ``geometry_msgs/Twist`` (or ``TwistStamped``) of a command, as rosbridge JSON."""
    twist = {"linear": {"x": float(command.v_mps), "y": 0.0, "z": 0.0},
             "angular": {"x": 0.0, "y": 0.0, "z": float(command.omega_radps)}}
    if not stamped:
        return twist
    return {"header": {"stamp": time_msg(t_s), "frame_id": frame}, "twist": twist}


def twist_type(stamped: bool) -> str:
    """The message type of ``/cmd_vel``."""
    return "geometry_msgs/msg/TwistStamped" if stamped else "geometry_msgs/msg/Twist"
