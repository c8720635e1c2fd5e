"""The lidar perception pipeline: scan -> people detections -> (faults) -> tracker -> ``HumanTrack``s.

``LidarPerception.update`` takes one scan (its returns, the scanner's position, the
static map) and returns the confirmed tracks. ``obstacle_returns`` is the other
half of the contract with the planner: the returns neither the map nor a confirmed
track explains, which the planner treats as obstacles (``planner.mapping`` marks
every laser hit no track explains as occupied), so a person the tracker misses is
never free space.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from perception.detect import DetectorParams, StaticMap, segment_scan
from perception.faults import FaultParams, apply_faults
from perception.tracker import LidarTracker, ScanView, TrackerParams
from planner.state import GridSpec, HumanTrack

#: where the planner's people come from: the simulator's visible humans, or the lidar tracker
PERCEPTION_MODES: tuple[str, ...] = ("truth", "tracker")


@dataclass(frozen=True)
class PerceptionConfig:
    """Which people the planner gets, and how the tracker path fails.

    Attributes:
        mode: ``"truth"`` (the simulator's visible humans, exact) or ``"tracker"``.
        faults: fault model of the tracker path (ignored for truth).
        detector: detector settings.
        tracker: tracker settings.
    """

    mode: Literal["truth", "tracker"] = "truth"
    faults: FaultParams = field(default_factory=FaultParams)
    detector: DetectorParams = field(default_factory=DetectorParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)

    def __post_init__(self) -> None:
        if self.mode not in PERCEPTION_MODES:
            raise ValueError(f"unknown perception {self.mode!r}; valid: {', '.join(PERCEPTION_MODES)}")


#: ``perception_spec`` field names of the fault parameters, in order
_SPEC_FIELDS = (("miss", "miss_rate"), ("fp", "false_positives_per_scan"), ("noise", "position_noise_m"),
                ("latency", "latency_s"))


def perception_spec(faults: FaultParams) -> str:
    """The tracker path with ``faults`` as a canonical text, ``tracker:miss=0.1,fp=0.05,noise=0.05,latency=0.1``
    (a sweep's episode config holds it; ``parse_perception_spec`` reads it back)."""
    return "tracker:" + ",".join(f"{short}={getattr(faults, name):g}" for short, name in _SPEC_FIELDS)


def parse_perception_spec(spec: str) -> PerceptionConfig:
    """``"truth"``, ``"tracker"`` (the default faults) or a ``perception_spec`` text as a config.

    Raises:
        ValueError: an unknown mode or field, or a fault parameter out of range.
    """
    mode, _, fields = spec.partition(":")
    if mode == "truth" and not fields:
        return PerceptionConfig()
    if mode != "tracker":
        raise ValueError(f"unknown perception {spec!r}; valid: {', '.join(PERCEPTION_MODES)}")
    names = dict(_SPEC_FIELDS)
    values: dict[str, float] = {}
    for item in filter(None, fields.split(",")):
        short, _, text = item.partition("=")
        if short not in names:
            raise ValueError(f"unknown perception field {short!r} in {spec!r}; valid: {', '.join(names)}")
        values[names[short]] = float(text)
    return PerceptionConfig(mode="tracker", faults=FaultParams(**{**FaultParams().__dict__, **values}))


class LidarPerception:
    """People tracked from a robot's own 2D lidar.

    Args:
        config: detector, faults and tracker settings (its ``mode`` is not read).
        rng: generator of the faults (None: seed 0).
    """

    def __init__(self, config: PerceptionConfig | None = None, rng: np.random.Generator | None = None) -> None:
        self.config = config or PerceptionConfig(mode="tracker")
        self.tracker = LidarTracker(self.config.tracker)
        self.rng = rng or np.random.default_rng(0)
        self._map: StaticMap | None = None
        self._pending: deque[tuple[float, np.ndarray, ScanView]] = deque()
        #: detections of the latest scan, before the faults (for inspection)
        self.last_detections_W: np.ndarray = np.zeros((0, 2))

    def reset(self) -> None:
        """Forget every track and every scan in flight."""
        self.tracker.reset()
        self._pending.clear()
        self.last_detections_W = np.zeros((0, 2))

    def static_map(self, grid: GridSpec, occupied: np.ndarray) -> StaticMap:
        """The map's distance transform, kept while the map stays the same."""
        occ = np.asarray(occupied, dtype=bool)
        key = (grid, occ.shape, hash(np.packbits(occ).tobytes()))
        if self._map is None or self._map.key != key:
            self._map = StaticMap(grid, occ)
        return self._map

    def update(
        self,
        time_s: float,
        points_W: np.ndarray,
        sensor_W: np.ndarray,
        grid: GridSpec,
        static_occupied: np.ndarray,
    ) -> tuple[HumanTrack, ...]:
        """Fuse one scan; the confirmed tracks predicted to ``time_s``.

        The tracker has fused the scans up to ``time_s - latency`` (the fault model's late
        detections); each emitted track is predicted forward on its filter's constant
        velocity to ``time_s``, the observation's time, so the known latency is compensated
        (with no latency the tracks are as of the scan itself).

        Args:
            time_s: the scan's time [s].
            points_W: ``(N, 2)`` [m] the scan's returns in the world frame.
            sensor_W: ``(2,)`` [m] the scanner's position.
            grid: the static map's geometry.
            static_occupied: ``(rows, cols)`` bool, the static map.
        """
        smap = self.static_map(grid, static_occupied)
        sensor = np.asarray(sensor_W, dtype=float).reshape(2)
        pts = np.asarray(points_W, dtype=float).reshape(-1, 2)
        seg = segment_scan(pts, sensor, smap, self.config.detector)
        dets = np.array([[*d.position_W, float(d.partial)] for d in seg.detections]).reshape(-1, 3)
        self.last_detections_W = dets[:, :2]
        faulty = apply_faults(dets, sensor, smap, self.config.faults, self.rng, self.config.tracker.lidar_range_m)
        self._pending.append((float(time_s), faulty, ScanView(sensor, pts)))
        due = float(time_s) - self.config.faults.latency_s + 1e-9
        while self._pending and self._pending[0][0] <= due:
            t, d, view = self._pending.popleft()
            self.tracker.update(t, d[:, :2], view, d[:, 2] > 0.5)
        return self.tracker.tracks(at_time_s=float(time_s))


def obstacle_returns(
    points_W: np.ndarray,
    static_map: StaticMap,
    tracks: tuple[HumanTrack, ...],
    tolerance_m: float = 0.12,
    track_margin_m: float = 0.25,
) -> np.ndarray:
    """Returns ``(K, 2)`` [m] explained by neither the map nor a track: obstacles, fail-safe sources.

    A return farther than ``tolerance_m`` from every occupied map cell and farther
    than ``radius + track_margin_m`` from every track (the planner's own test for a
    hit a track explains, ``planner.mapping.unexplained_laser``).
    """
    pts = np.asarray(points_W, dtype=float).reshape(-1, 2)
    pts = pts[~static_map.explains(pts, tolerance_m)]
    if not tracks or not len(pts):
        return pts
    centres = np.array([t.position_W for t in tracks], dtype=float)
    radii = np.array([t.radius_m for t in tracks]) + track_margin_m
    d2 = ((pts[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    return pts[np.all(d2 > radii[None, :] ** 2, axis=1)]
