"""People from the robot's own lidar: detection, tracking and a fault model (issue 33, item 4).

The API, all in the world frame ``W`` of ``planner.state`` (metres, seconds):

- ``LidarPerception(config, rng)``: the whole pipeline, one object per robot.
  ``update(time_s, points_W, sensor_W, grid, static_occupied) -> tuple[HumanTrack, ...]``
  takes one scan's returns ``(N, 2)``, the scanner's position ``(2,)`` and the static
  map (``GridSpec`` plus its ``(rows, cols)`` bool occupied cells) and returns the
  confirmed tracks, ready for ``Observation.tracks``. ``reset()`` forgets them.
  Pass the whole scan on as ``Observation.laser_W`` too: the planner marks every
  return no track explains as an obstacle, so a person the tracker misses is never
  free space (``obstacle_returns`` lists those returns).
- ``PerceptionConfig(mode, faults, detector, tracker)``: ``mode`` is ``"truth"``
  (the simulator's visible humans) or ``"tracker"``; ``FaultParams`` (missed
  detections, false positives per scan, position noise, latency; ``FaultParams.none()``
  for a clean detector) perturb the detections between detector and tracker.
  ``perception_spec`` / ``parse_perception_spec`` write and read a tracker config as
  one canonical text (a sweep episode's ``perception``).
- Lower levels: ``segment_scan`` / ``StaticMap`` (``perception.detect``) split a scan
  into map returns, clusters and ``Detection``s; ``LidarTracker`` (``perception.tracker``)
  tracks detections ``(D, 2)`` with constant-velocity Kalman filters
  (``perception.kalman``) and Hungarian association.

This package imports only ``planner.state`` of ours: the simulator, the drivers
and the app use it; it uses none of them.
"""

from __future__ import annotations

from perception.detect import Detection, DetectorParams, ScanSegmentation, StaticMap, segment_scan
from perception.faults import FaultParams, apply_faults
from perception.pipeline import (
    PERCEPTION_MODES,
    LidarPerception,
    PerceptionConfig,
    obstacle_returns,
    parse_perception_spec,
    perception_spec,
)
from perception.tracker import LidarTracker, ScanView, TrackerParams

__all__ = [
    "PERCEPTION_MODES",
    "Detection",
    "DetectorParams",
    "FaultParams",
    "LidarPerception",
    "LidarTracker",
    "PerceptionConfig",
    "ScanSegmentation",
    "ScanView",
    "StaticMap",
    "TrackerParams",
    "apply_faults",
    "obstacle_returns",
    "parse_perception_spec",
    "perception_spec",
    "segment_scan",
]
