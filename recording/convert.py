"""One tick's snapshot as recording messages (Foxglove schemas and JSON).

The control loop of the peek-and-pass planner (Sharma & How, "Look Before You
Leap") publishes one immutable ``recording.snapshot.Snapshot`` per tick; the
recording's writer thread hands each one to ``TickConverter.log``, which logs
it on the ``recording.channels.Channels``. Nothing here runs on the
control thread.

Frames: ``world`` is the hallway frame W (x along the hallway, y across, z
up); ``base_link`` is the robot (x forward). The grids are decoded from the
dashboard's own grid PNG (``recording.frames``), so Foxglove, the dashboard and the
replay show the very costmap the planner scored on.

Observations (``/planner/observation``) keep the planner's input exactly:
floats as JSON numbers (``repr`` round-trips), boolean layers as base64
``numpy.packbits``, the static map once per file (``/planner/static_map``)
under its CRC, and the laser hits to 2^-20 m (about 1 um) as base64 int32
first differences. Drawn points and laser ranges are rounded to 1/1024 m.
"""

from __future__ import annotations

import base64
import json
import math
import zlib
from typing import TYPE_CHECKING, Any

import numpy as np
from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    Grid,
    LaserScan,
    LinePrimitive,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector2,
    Vector3,
)

from planner.state import Observation, ScoredCandidate
from recording import channels as topics
from recording.channels import Channels

if TYPE_CHECKING:
    from recording.snapshot import Snapshot
    from recording.stream_settings import StreamSettings

WORLD = "world"
BASE = "base_link"
#: lidar bins over a full turn
LASER_BINS = 360
#: height of drawn bodies [m]
BODY_HEIGHT_M = 1.0
#: drawn points and laser ranges are rounded to multiples of this [m] (1/1024 m, about 1 mm):
#: a binary fraction leaves the low bits of each double zero, which compresses well
DRAW_QUANTUM_M = 1.0 / 1024.0


def quantize(values: np.ndarray) -> np.ndarray:
    """Values [m] rounded to ``DRAW_QUANTUM_M`` (display only; the planner's input is kept exact)."""
    return np.rint(np.asarray(values, dtype=float) / DRAW_QUANTUM_M) * DRAW_QUANTUM_M


def log_time_ns(wall_s: float) -> int:
    """Epoch seconds as MCAP log time [ns]."""
    return int(round(wall_s * 1e9))


def _yaw(theta_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta_rad / 2), w=math.cos(theta_rad / 2))


_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def _pose(x: float, y: float, z: float = 0.0, theta_rad: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=float(x), y=float(y), z=float(z)), orientation=_yaw(theta_rad))


def _cylinder(x: float, y: float, radius_m: float, color: Color) -> CylinderPrimitive:
    d = 2.0 * float(radius_m)
    return CylinderPrimitive(pose=_pose(x, y, BODY_HEIGHT_M / 2), size=Vector3(x=d, y=d, z=BODY_HEIGHT_M),
                             bottom_scale=1.0, top_scale=1.0, color=color)


def _line(xy: np.ndarray, color: Color, thickness_m: float, stride: int = 1) -> LinePrimitive:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if stride > 1 and len(xy) > 2:
        keep = np.arange(0, len(xy), stride)
        xy = xy[keep if keep[-1] == len(xy) - 1 else np.append(keep, len(xy) - 1)]
    pts = [Point3(x=x, y=y) for x, y in quantize(xy).tolist()]  # z = 0 costs no bytes
    return LinePrimitive(pose=_pose(0.0, 0.0), thickness=thickness_m, points=pts, color=color)


def cost_color(t: float) -> Color:
    """Candidate colour for a cost rank ``t`` in [0, 1]: green (best) to red (worst)."""
    t = min(max(t, 0.0), 1.0)
    return Color(r=min(1.0, 2 * t), g=min(1.0, 2 * (1 - t)), b=0.2, a=0.8)


def _decimate(n: int, keep: int) -> np.ndarray:
    if keep <= 0 or n == 0:
        return np.zeros(0, dtype=int)
    if n <= keep:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, keep).round().astype(int))


def _entity(ts: Timestamp, name: str, **primitives: Any) -> SceneEntity:
    return SceneEntity(timestamp=ts, frame_id=WORLD, id=name, **primitives)


def scene_update(snap: Snapshot, ts: Timestamp, settings: StreamSettings) -> SceneUpdate:
    """The scene of one tick: seven entities with fixed ids, each replacing its previous self."""
    obs, plan = snap.obs, snap.plan
    stride = settings.stream_time_stride
    robot, goal, humans, truth = [], [], [], []
    if obs is not None:
        r = obs.robot
        robot.append(_cylinder(r.x_m, r.y_m, obs.robot_radius_m, Color(r=0.18, g=0.53, b=0.87, a=1.0)))
        if obs.goal_W is not None:
            g = np.asarray(obs.goal_W, dtype=float)
            goal.append(SpherePrimitive(pose=_pose(g[0], g[1], 0.2), size=Vector3(x=0.4, y=0.4, z=0.4),
                                        color=Color(r=0.1, g=0.8, b=0.3, a=1.0)))
        humans = [_cylinder(h.position_W[0], h.position_W[1], h.radius_m,
                            Color(r=0.95, g=0.61, b=0.07, a=1.0)) for h in obs.tracks]
    if snap.truth:
        radii = snap.truth.get("radii_m", np.full(len(snap.truth["humans_W"]), 0.25))
        truth = [_cylinder(x, y, rr, Color(r=0.6, g=0.6, b=0.6, a=0.35))
                 for (x, y), rr in zip(np.asarray(snap.truth["humans_W"]), radii, strict=False)]
    predicted: list[LinePrimitive] = []
    if plan.predicted_W is not None and plan.predicted_W.size:
        pred = np.asarray(plan.predicted_W)
        for h in range(pred.shape[0]):
            for s in _decimate(pred.shape[1], settings.stream_samples):
                predicted.append(_line(pred[h, s], Color(r=0.61, g=0.35, b=0.71, a=0.5), 0.03, stride))
    psi: list[LinePrimitive] = []
    if plan.psi_W is not None and plan.psi_W.size:
        rollouts = np.asarray(plan.psi_W)
        psi = [_line(rollouts[i], Color(r=0.09, g=0.63, b=0.52, a=0.5), 0.03, stride)
               for i in _decimate(rollouts.shape[0], settings.stream_psi)]
    shown = plan.candidates[: settings.stream_candidates]
    n = max(len(shown) - 1, 1)
    candidates = [_line(np.asarray(c.states)[:, :2], cost_color(i / n), 0.03) for i, c in enumerate(shown)]
    chosen = [] if plan.chosen is None else [
        _line(np.asarray(plan.chosen.states)[:, :2], Color(r=0.1, g=0.4, b=1.0, a=1.0), 0.08)]
    return SceneUpdate(entities=[
        _entity(ts, "robot", cylinders=robot), _entity(ts, "goal", spheres=goal),
        _entity(ts, "humans", cylinders=humans), _entity(ts, "truth", cylinders=truth),
        _entity(ts, "predicted", lines=predicted), _entity(ts, "psi", lines=psi),
        _entity(ts, "candidates", lines=candidates), _entity(ts, "plan", lines=chosen),
    ])


def frame_transform(obs: Observation, ts: Timestamp) -> FrameTransform:
    r = obs.robot
    return FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=BASE,
                          translation=Vector3(x=r.x_m, y=r.y_m, z=0.0), rotation=_yaw(r.theta_rad))


def laser_scan(obs: Observation, ts: Timestamp) -> LaserScan:
    """The lidar hits as ranges in ``LASER_BINS`` bins from -pi (nearest hit per bin, inf when none)."""
    r = obs.robot
    pts = np.asarray(obs.laser_W, dtype=float).reshape(-1, 2) - np.array([r.x_m, r.y_m])
    ranges = np.full(LASER_BINS, np.inf)
    if len(pts):
        ang = np.mod(np.arctan2(pts[:, 1], pts[:, 0]) - r.theta_rad + math.pi, 2 * math.pi)
        idx = np.minimum((ang / (2 * math.pi) * LASER_BINS).astype(int), LASER_BINS - 1)
        np.minimum.at(ranges, idx, np.hypot(pts[:, 0], pts[:, 1]))
    step = 2 * math.pi / LASER_BINS
    return LaserScan(timestamp=ts, frame_id=BASE, pose=_pose(0.0, 0.0), start_angle=-math.pi,
                     end_angle=math.pi - step, ranges=np.where(np.isfinite(ranges), quantize(ranges),
                                                               np.inf).tolist())


def decode_grid_png(grid_message: bytes) -> tuple[dict[str, Any], np.ndarray]:
    """The dashboard grid message (``recording.frames``) and its ``(rows, cols, 3)`` uint8 pixels."""
    msg = json.loads(grid_message)
    png = base64.b64decode(msg["png"])
    rows, cols = int(msg["rows"]), int(msg["cols"])
    pos, idat = 8, b""
    while pos < len(png):  # length, type, data, crc
        length = int.from_bytes(png[pos:pos + 4], "big")
        kind = png[pos + 4:pos + 8]
        if kind == b"IDAT":
            idat += png[pos + 8:pos + 8 + length]
        pos += 12 + length
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(rows, 1 + cols * 3)
    return msg, raw[:, 1:].reshape(rows, cols, 3)  # filter byte 0 on every row (recording.frames)


def _grid(msg: dict[str, Any], ts: Timestamp, layers: dict[str, np.ndarray]) -> Grid:
    rows, cols = int(msg["rows"]), int(msg["cols"])
    names = list(layers)
    data = np.stack([layers[k] for k in names], axis=-1).astype(np.uint8)
    res = float(msg["resolution"])
    return Grid(timestamp=ts, frame_id=WORLD, pose=_pose(msg["origin"][0], msg["origin"][1]),
                column_count=cols, cell_size=Vector2(x=res, y=res), row_stride=cols * len(names),
                cell_stride=len(names),
                fields=[PackedElementField(name=k, offset=i, type=PackedElementFieldNumericType.Uint8)
                        for i, k in enumerate(names)],
                data=data.reshape(rows, cols * len(names)).tobytes())


def pack_bits(mask: np.ndarray) -> str:
    return base64.b64encode(np.packbits(np.asarray(mask, dtype=bool).ravel()).tobytes()).decode()


def unpack_bits(text: str, shape: tuple[int, int]) -> np.ndarray:
    bits = np.unpackbits(np.frombuffer(base64.b64decode(text), dtype=np.uint8))
    return bits[: shape[0] * shape[1]].reshape(shape).astype(bool)


#: laser hits in the observation: integer multiples of this [m] (2^-20 m, about 1 um, finer
#: than float32 at hallway distances), x column then y column, first differences as int32
LASER_QUANTUM_M = 2.0 ** -20


def pack_laser(laser_W: np.ndarray) -> str:
    """``(N, 2)`` [m] hits as base64 int32 first differences (consecutive hits are close: they compress)."""
    q = np.rint(np.asarray(laser_W, dtype=float).reshape(-1, 2).T.ravel() / LASER_QUANTUM_M).astype(np.int64)
    return base64.b64encode(np.diff(q, prepend=0).astype("<i4").tobytes()).decode()


def unpack_laser(text: str) -> np.ndarray:
    q = np.cumsum(np.frombuffer(base64.b64decode(text), dtype="<i4").astype(np.int64))
    return (q.reshape(2, -1).T * LASER_QUANTUM_M).astype(float)


def _array(value: np.ndarray | None) -> Any:
    return None if value is None else np.asarray(value, dtype=float).tolist()


def static_crc(obs: Observation) -> int:
    return zlib.crc32(np.packbits(np.asarray(obs.static_occupied, dtype=bool).ravel()).tobytes())


def observation_dict(obs: Observation, crc: int) -> dict[str, Any]:
    """The planner input as JSON-ready data (``recording.reader.observation_from`` inverts it)."""
    r = obs.robot
    g = obs.grid
    return {
        "time_s": obs.time_s,
        "robot": {"x_m": r.x_m, "y_m": r.y_m, "theta_rad": r.theta_rad, "v_mps": r.v_mps,
                  "omega_radps": r.omega_radps},
        "goal_W": _array(obs.goal_W),
        "tracks": [{"track_id": int(h.track_id), "position_W": _array(h.position_W),
                    "velocity_W": _array(h.velocity_W), "history_W": _array(h.history_W),
                    "history_dt_s": h.history_dt_s, "radius_m": h.radius_m} for h in obs.tracks],
        "grid": {"origin_x_m": g.origin_x_m, "origin_y_m": g.origin_y_m,
                 "resolution_m": g.resolution_m, "rows": g.rows, "cols": g.cols},
        "static_crc": crc,
        "visible_bits": pack_bits(obs.visible),
        "laser_delta": pack_laser(obs.laser_W),
        "robot_radius_m": obs.robot_radius_m,
        "v_max_mps": obs.v_max_mps,
        "route_W": _array(obs.route_W),
    }


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _candidate(c: ScoredCandidate | None) -> dict[str, Any] | None:
    if c is None:
        return None
    return {"total": _finite(c.total), "terms": {k: _finite(v) for k, v in c.terms.items()}}


def plan_dict(snap: Snapshot) -> dict[str, Any]:
    plan = snap.plan
    return {
        "seq": snap.seq, "maneuver": str(plan.maneuver), "reason": plan.reason,
        "command": {"v_mps": plan.command.v_mps, "omega_radps": plan.command.omega_radps},
        "compute_ms": plan.compute_ms, "chosen": _candidate(plan.chosen),
        "candidates": [_candidate(c) for c in plan.candidates],
        "extras": {k: _finite(float(v)) for k, v in plan.extras.items()},
    }


def governor_dict(snap: Snapshot) -> dict[str, Any]:
    d = snap.decision
    out: dict[str, Any] = {"seq": snap.seq, "mode": str(snap.mode), "estop": snap.estop,
                           "faults": list(snap.faults), "drive": snap.drive.state.value}
    if d is None:
        out["source"] = None
        return out
    out.update({
        "source": str(d.source), "reasons": list(d.reasons),
        "command": {"v_mps": d.command.v_mps, "omega_radps": d.command.omega_radps},
        "requested": {"v_mps": d.requested.v_mps, "omega_radps": d.requested.omega_radps},
        "nearest_human_m": _finite(d.nearest_human_m), "v_allowed_mps": _finite(d.v_allowed_mps),
        "failsafe_v_bound_mps": _finite(d.failsafe_v_bound_mps), "failsafe_margin_s": _finite(d.failsafe_margin_s),
        "failsafe_clipped": d.failsafe_clipped, "failsafe_contingency": d.failsafe_contingency,
    })
    return out


def _clean(value: Any) -> Any:
    """JSON-ready data: non-finite floats -> None, numpy scalars unwrapped, tuples -> lists."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _dumps(value: Any) -> bytes:
    try:
        return json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
    except (ValueError, TypeError):
        return json.dumps(_clean(value), allow_nan=False, separators=(",", ":"), default=str).encode()


class TickConverter:
    """Logs snapshots on the channels; remembers what the ``change`` channels last sent.

    Used by one writer thread only. ``restart()`` (a new file opened) makes the
    next tick resend every ``change`` channel, so each file stands alone.
    """

    def __init__(self, channels: Channels, settings: StreamSettings) -> None:
        self.channels = channels
        self.settings = settings
        self.restart()

    def restart(self) -> None:
        self._grid_version = -1
        self._costmap_crc: int | None = None
        self._params_key: tuple[int, str] | None = None
        self._static_crc: int | None = None

    def log(self, snap: Snapshot) -> None:
        t_ns = log_time_ns(snap.wall_s)
        ts = Timestamp.from_epoch_secs(snap.wall_s)
        ch = self.channels
        obs = snap.obs
        ch.scene.log(scene_update(snap, ts, self.settings), log_time=t_ns)
        if obs is not None:
            ch.tf.log(frame_transform(obs, ts), log_time=t_ns)
            ch.laser.log(laser_scan(obs, ts), log_time=t_ns)
            crc = static_crc(obs)
            if crc != self._static_crc:
                self._static_crc = crc
                ch.log_json(topics.STATIC_MAP.name, _dumps(
                    {"static_crc": crc, "rows": obs.grid.rows, "cols": obs.grid.cols,
                     "bits": pack_bits(obs.static_occupied)}), t_ns)
            ch.log_json(topics.OBSERVATION.name, _dumps({"seq": snap.seq, **observation_dict(obs, crc)}),
                        t_ns)
        if snap.grid and snap.grid_version != self._grid_version:
            self._grid_version = snap.grid_version
            msg, rgb = decode_grid_png(snap.grid)
            cost, occupied = rgb[..., 0], rgb[..., 2]
            crc = zlib.crc32(occupied.tobytes(), zlib.crc32(cost.tobytes()))
            if crc != self._costmap_crc:  # the static cost rarely changes; Y(t) does every tick
                self._costmap_crc = crc
                ch.costmap.log(_grid(msg, ts, {"cost": cost, "occupied": occupied}), log_time=t_ns)
            ch.visibility.log(_grid(msg, ts, {"visible": rgb[..., 1]}), log_time=t_ns)
            ch.log_json(topics.GRID.name, snap.grid, t_ns)
        key = (snap.params_version, snap.planner)
        if key != self._params_key:
            self._params_key = key
            ch.log_json(topics.PARAMS.name, _dumps(
                {"seq": snap.seq, "planner": snap.planner, "predictor": snap.predictor,
                 "params_version": snap.params_version, "params": snap.params}), t_ns)
        ch.log_json(topics.PLAN.name, _dumps(plan_dict(snap)), t_ns)
        ch.log_json(topics.GOVERNOR.name, _dumps(governor_dict(snap)), t_ns)
        mission = None if snap.mission is None else {
            "id": snap.mission.mission_id, "goal": [snap.mission.goal_x_m, snap.mission.goal_y_m],
            "status": str(snap.mission.status), "demo": snap.mission.demo}
        ch.log_json(topics.METRICS.name, _dumps(
            {"seq": snap.seq, "metrics": snap.metrics, "mission": mission}), t_ns)
        if snap.frame:
            ch.log_json(topics.FRAME.name, snap.frame, t_ns)
