"""Stream frames: one tick's snapshot as compact JSON, and the grid as a PNG.

The dashboard for the peek-and-pass planner of Sharma & How ("Look Before You
Leap", MIT) draws what the planner saw and chose. Each tick is encoded once, in
the loop thread, and the same bytes go to every WebSocket client.

Frame (``type: "frame"``): time, robot, goal, seen humans, simulator truth,
predicted samples ``(H, S', T, 2)`` and Psi rollouts ``(P', T, 2)`` decimated
to the configured counts, the top-N candidates with their cost terms, the
chosen plan, maneuver label, governor decision, params with their version,
metrics and mission. Bulk positions (keys ending ``_cm``: candidate and plan
paths, predicted samples, Psi, laser points) are integer centimetres; the rest
are metres rounded to centimetres.

Grid (``type: "grid"``): an RGB PNG, base64, one pixel per cell of the
planner's own costmap (``planner.mapping.build_costmap`` over the whole map,
at the planner's cell size, inflation band and peak), row 0 at ``origin_y``
(the client flips it): R = p_coll^0 x 255 (255 in the lethal zone), G = 255
where the sensors see the cell now (Y(t)), B = 255 on occupied cells. Sent
when it changes; the stream resends the latest one at least once a second.

Both messages are pydantic models (``recording.stream_schema``), so the frame has a
published JSON Schema; pydantic-core encodes them. Encoding runs in the loop
thread after the loop has released its lock.
"""

from __future__ import annotations

import base64
import math
import struct
import zlib
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.config import PlannerParams
from planner.mapping import Costmap, StaticClearance, build_costmap, map_bounds, resample_layer
from planner.state import GridSpec, Observation, PlanResult, ScoredCandidate
from recording.stream_schema import GridMessage, StreamFrame
from recording.stream_settings import StreamSettings

if TYPE_CHECKING:
    from recording.snapshot import Snapshot

#: the peek-and-pass planner's defaults, for planners whose parameters have no costmap fields
_DEFAULTS = PlannerParams()

def degraded_dict(snap: Snapshot) -> dict[str, Any] | None:
    """How the tick's soft search was shrunk because ticks ran late (None: planned as set);
    the stream frame's and ``/api/state``'s ``degraded``."""
    d = snap.degraded
    if d is None:
        return None
    return {"level": d.level, "shrunk": dict(d.shrunk), "configured": dict(d.configured),
            "smoothed_ms": d.smoothed_ms, "reason": d.reason}


def encode_png_rgb(rgb: np.ndarray) -> bytes:
    """Encode an ``(rows, cols, 3)`` uint8 image as PNG (filter 0, zlib level 6)."""
    rows, cols, _ = rgb.shape
    raw = np.zeros((rows, 1 + cols * 3), dtype=np.uint8)
    raw[:, 1:] = rgb.reshape(rows, cols * 3)

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", cols, rows, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def planner_costmap(
    obs: Observation, params: Mapping[str, Any], clearance: StaticClearance | None = None
) -> Costmap:
    """The costmap the planner scores rollouts on, over the whole map of ``obs``.

    Cell size, inflation band and peak come from the planner's ``params``
    (``costmap_resolution_m``, ``inflation_m``, ``inflation_peak``), the
    peek-and-pass defaults where it has none.
    """
    def get(name: str) -> float:
        value = params.get(name)
        return float(value) if isinstance(value, int | float) else float(getattr(_DEFAULTS, name))

    return build_costmap(obs, map_bounds(obs.grid), get("costmap_resolution_m"), get("inflation_m"),
                         get("inflation_peak"), static_clearance=clearance)


def grid_rgb(costmap: Costmap, visible: np.ndarray) -> np.ndarray:
    """``(rows, cols, 3)`` uint8: R = cost x 255, G = visible, B = occupied."""
    rgb = np.empty(costmap.cost.shape + (3,), dtype=np.uint8)
    rgb[..., 0] = np.rint(np.clip(costmap.cost, 0.0, 1.0) * 255.0)
    rgb[..., 1] = np.asarray(visible, dtype=bool) * np.uint8(255)
    rgb[..., 2] = costmap.occupied * np.uint8(255)
    return rgb


def _xy(array: np.ndarray | None) -> Any:
    if array is None:
        return None
    arr = np.asarray(array, dtype=float)
    return np.round(np.nan_to_num(arr, nan=0.0, posinf=0.0, neginf=0.0), 2).tolist()


def _cm(array: np.ndarray) -> Any:
    """Positions [m] as nested lists of integer centimetres (compact, fast to encode)."""
    arr = np.nan_to_num(np.asarray(array, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    return np.rint(arr * 100.0).astype(np.int32).tolist()


def failsafe_v_bound(snap: Snapshot) -> float | None:
    """``failsafe_v_bound_mps`` of the tick: the planner's test when it ran, else the governor's [m/s]."""
    if snap.plan.failsafe is not None:
        return _finite(snap.plan.failsafe.v_bound_mps)
    return None if snap.decision is None else _finite(snap.decision.failsafe_v_bound_mps)


def _failsafe(plan: PlanResult, front_points: int) -> dict[str, Any] | None:
    """The planner's stored contingency and reachable front (decimated) for drawing."""
    view = plan.failsafe
    if view is None:
        return None
    front = np.asarray(view.front_W, dtype=float).reshape(-1, 2)
    return {
        "running": view.running_contingency,
        "admissible": int(view.admissible),
        "contingency_cm": _cm(np.asarray(view.contingency_W, dtype=float).reshape(-1, 2)),
        "front_cm": _cm(front[_decimate(len(front), front_points)]),
    }


def _finite(value: float) -> float | None:
    return round(float(value), 4) if math.isfinite(value) else None


def _decimate(n: int, keep: int) -> np.ndarray:
    if keep <= 0 or n == 0:
        return np.zeros(0, dtype=int)
    if n <= keep:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, keep).round().astype(int))


def _strided(n: int, stride: int) -> np.ndarray:
    """Every ``stride``-th index of ``n``, always keeping the last one."""
    idx = np.arange(0, n, stride)
    return idx if n == 0 or idx[-1] == n - 1 else np.append(idx, n - 1)


def _candidate(c: ScoredCandidate) -> dict[str, Any]:
    return {
        "xy_cm": _cm(np.asarray(c.states)[:, :2]),
        "total": _finite(c.total),
        "terms": {k: _finite(v) for k, v in c.terms.items()},
    }


class FrameEncoder:
    """Turns snapshots into frame and grid bytes; keeps the grid cache between ticks.

    Used by the loop thread only (not thread-safe).
    """

    def __init__(self, settings: StreamSettings) -> None:
        self.settings = settings
        self._clearance = StaticClearance()
        self._grid_key: tuple[GridSpec, int] | None = None
        self._grid_version = 0
        self._grid_bytes = b""

    def encode(self, snap: Snapshot, hallway: tuple[float, float] | None) -> Snapshot:
        """Return ``snap`` with ``frame``, ``grid`` and ``grid_version`` filled in."""
        if snap.obs is not None:
            self._update_grid(snap.obs, snap.params)
        data = self.frame_model(snap, hallway).model_dump_json().encode()
        return replace(snap, frame=data, grid=self._grid_bytes, grid_version=self._grid_version)

    def _update_grid(self, obs: Observation, params: Mapping[str, Any]) -> None:
        costmap = planner_costmap(obs, params, self._clearance)
        visible = resample_layer(obs, costmap.grid, obs.visible, outside=False)
        rgb = grid_rgb(costmap, visible)
        key = (costmap.grid, zlib.crc32(rgb.tobytes()))
        if key == self._grid_key:
            return
        self._grid_key = key
        self._grid_version += 1
        self._grid_bytes = self.grid_message(costmap.grid, encode_png_rgb(rgb),
                                             self._grid_version).model_dump_json().encode()

    @staticmethod
    def grid_message(grid: GridSpec, png: bytes, version: int) -> GridMessage:
        return GridMessage(
            version=version,
            origin=(grid.origin_x_m, grid.origin_y_m),
            resolution=grid.resolution_m,
            rows=grid.rows,
            cols=grid.cols,
            png=base64.b64encode(png).decode(),
        )

    def frame_dict(self, snap: Snapshot, hallway: tuple[float, float] | None) -> dict[str, Any]:
        """The frame of one snapshot as plain JSON-ready data (what ``frame_model`` validates)."""
        s = self.settings
        obs, plan, dec = snap.obs, snap.plan, snap.decision
        frame: dict[str, Any] = {
            "type": "frame",
            "seq": snap.seq,
            "wall": snap.wall_s,
            "t": None if obs is None else round(obs.time_s, 3),
            "scenario": snap.scenario,
            "hallway": None if hallway is None else {"length": hallway[0], "width": hallway[1]},
            "mode": snap.mode,
            "estop": snap.estop,
            "faults": list(snap.faults),
            "drive": snap.drive.state.value,
            "planner": snap.planner,
            "predictor": snap.predictor,
            "params": snap.params,
            "params_version": snap.params_version,
            "maneuver": str(plan.maneuver),
            "reason": plan.reason,
            "compute_ms": round(plan.compute_ms, 2),
            "tick_ms": round(snap.tick_ms, 2),
            "rate_hz": round(snap.rate_hz, 2),
            "metrics": {k: v for k, v in snap.metrics.items() if _json_scalar(v)},
            "grid_version": self._grid_version,
            "held": None if snap.held is None else {"kind": str(snap.held.kind), "reason": snap.held.reason},
            "demo": snap.demo,
            "degraded": degraded_dict(snap),
        }
        if snap.mission is not None:
            m = snap.mission
            frame["mission"] = {"id": m.mission_id, "goal": [m.goal_x_m, m.goal_y_m],
                                "status": str(m.status), "demo": m.demo}
        else:
            frame["mission"] = None
        if dec is not None:
            frame["command"] = {"v": round(dec.command.v_mps, 3),
                                "omega": round(dec.command.omega_radps, 3)}
            frame["source"] = str(dec.source)
            frame["safety"] = list(dec.reasons)
            frame["nearest_human_m"] = _finite(dec.nearest_human_m)
            frame["governor_clipped"] = dec.failsafe_clipped
        frame["failsafe_v_bound_mps"] = failsafe_v_bound(snap)
        frame["failsafe"] = _failsafe(plan, s.stream_front)
        if obs is not None:
            r = obs.robot
            frame["robot"] = {"x": round(r.x_m, 3), "y": round(r.y_m, 3),
                              "theta": round(r.theta_rad, 4), "v": round(r.v_mps, 3),
                              "omega": round(r.omega_radps, 3), "radius": obs.robot_radius_m}
            frame["goal"] = None if obs.goal_W is None else _xy(obs.goal_W)
            frame["humans"] = [
                {"id": h.track_id, "x": round(float(h.position_W[0]), 2),
                 "y": round(float(h.position_W[1]), 2), "vx": round(float(h.velocity_W[0]), 2),
                 "vy": round(float(h.velocity_W[1]), 2), "r": h.radius_m}
                for h in obs.tracks
            ]
            laser = np.asarray(obs.laser_W).reshape(-1, 2)
            frame["laser_cm"] = _cm(laser[_decimate(len(laser), 180)])
        if snap.truth:
            humans = snap.truth["humans_W"]
            radii = snap.truth.get("radii_m", np.full(len(humans), 0.25))
            frame["truth"] = [[round(float(x), 2), round(float(y), 2), round(float(rr), 2)]
                              for (x, y), rr in zip(humans, radii, strict=False)]
        if plan.predicted_W is not None and plan.predicted_W.size:
            pred = np.asarray(plan.predicted_W)
            pred = pred[:, _decimate(pred.shape[1], s.stream_samples)]
            frame["predicted_cm"] = _cm(pred[:, :, _strided(pred.shape[2], s.stream_time_stride)])
        if plan.psi_W is not None and plan.psi_W.size:
            psi = np.asarray(plan.psi_W)
            psi = psi[_decimate(psi.shape[0], s.stream_psi)]
            frame["psi_cm"] = _cm(psi[:, _strided(psi.shape[1], s.stream_time_stride)])
        frame["candidates"] = [_candidate(c) for c in plan.candidates[: s.stream_candidates]]
        frame["chosen"] = None if plan.chosen is None else _candidate(plan.chosen)
        return frame

    def frame_model(self, snap: Snapshot, hallway: tuple[float, float] | None) -> StreamFrame:
        """The typed frame of one snapshot (pydantic-core validates the plain data)."""
        return StreamFrame.model_validate(self.frame_dict(snap, hallway))


def _json_scalar(value: Any) -> bool:
    if isinstance(value, bool | int | str) or value is None:
        return True
    return isinstance(value, float) and math.isfinite(value)
