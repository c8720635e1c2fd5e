"""People from the robot's own lidar on the ROS path: the seam and the ``perception`` tracker in it.

The seam: the observation builder (``drivers.ros.observation``) hands a
``PeopleSource`` one ``ScanFrame`` per scan when no tracks topic feeds it, and
takes its ``HumanTrack``s as the observation's people.

``TrackerPeople`` plugs ``perception.LidarPerception`` into the observation
builder's seam (``drivers.ros.observation.PeopleSource``): each scan's returns,
the laser's position and the map accumulated before the scan go in, the
confirmed tracks come out. A robot's lidar is the real thing, so the fault
model is off (``FaultParams.none()``: no simulated misses, false positives,
noise or latency), and the detector rejects walls seen edge-on
(``ROS_DETECTOR``: the accumulated map lags behind the scans where a wall is
seen at a grazing angle, and its sparse returns there fall apart into
body-sized clusters). The tracker's range is the scan's ``range_max``.

``people_source(name)`` gives a fresh source per builder: ``"tracker"`` (the
default of the live ``ros`` backend and ``replan-rosbag`` when no tracks topic
is given) or ``"none"`` (``no_people``: nobody is tracked, and every return is
an obstacle the planner keeps clear of).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception import DetectorParams, FaultParams, LidarPerception, PerceptionConfig
from planner.state import GridSpec, HumanTrack


@dataclass(frozen=True)
class ScanFrame:
    """What a people detector gets per scan, everything in ``W`` (the odometry frame).

    Attributes:
        time_s: observation time of the scan [s].
        origin_W: ``(2,)`` the laser's position [m].
        points_W: ``(N, 2)`` the returns [m].
        grid: the map's geometry; ``static_occupied``: the map before this scan.
        range_max_m: the scanner's range (the scan's ``range_max``) [m].
    """

    time_s: float
    origin_W: np.ndarray
    points_W: np.ndarray
    grid: GridSpec
    static_occupied: np.ndarray
    range_max_m: float = math.inf


#: the seam for people from the robot's own lidar: scans in, tracks out
PeopleSource = Callable[[ScanFrame], tuple[HumanTrack, ...]]


def no_people(frame: ScanFrame) -> tuple[HumanTrack, ...]:
    """The ``PeopleSource`` of nobody (every return is an obstacle to the planner)."""
    return ()


#: the names of ``people_source`` (``--people``, ``PEEKPASS_ROS_PEOPLE``)
PEOPLE_SOURCES: tuple[str, ...] = ("tracker", "none")
#: the detector on an accumulated map: a cluster deeper than 1.5 times its width is a wall seen edge-on
ROS_DETECTOR = DetectorParams(max_depth_ratio=1.5)


class TrackerPeople:
    """The lidar people tracker as a ``PeopleSource`` (module docstring); one per observation builder.

    Args:
        config: detector and tracker settings (None: ``ROS_DETECTOR``, the default tracker, no faults).
    """

    def __init__(self, config: PerceptionConfig | None = None) -> None:
        self.perception = LidarPerception(
            config or PerceptionConfig(mode="tracker", faults=FaultParams.none(), detector=ROS_DETECTOR))

    def __call__(self, frame: ScanFrame) -> tuple[HumanTrack, ...]:
        """The confirmed tracks after fusing ``frame``."""
        tracker = self.perception.tracker
        if math.isfinite(frame.range_max_m) and frame.range_max_m != tracker.params.lidar_range_m:
            tracker.params = dataclasses.replace(tracker.params, lidar_range_m=frame.range_max_m)
        return self.perception.update(frame.time_s, frame.points_W, frame.origin_W, frame.grid,
                                      frame.static_occupied)

    def reset(self) -> None:
        """Forget every track."""
        self.perception.reset()


def people_source(name: str) -> PeopleSource:
    """A fresh ``PeopleSource`` by name: ``"tracker"`` or ``"none"``.

    Raises:
        ValueError: another name.
    """
    if name == "tracker":
        return TrackerPeople()
    if name == "none":
        return no_people
    raise ValueError(f"unknown people source {name!r}; valid: {', '.join(PEOPLE_SOURCES)}")
