"""The planner's ``Observation`` from a robot's own scans and odometry, built causally.

Shared by the live ROS 2 backend and ``peekpass replan-rosbag``: messages go
in (``add_odom``, ``add_scan``, ``add_people``, ``add_map``) in the order they
arrived, and ``build`` makes the observation from what came so far, never
from later messages. Everything is in the odometry frame, which is the
planner's world frame ``W`` here.

- static map: the map topic when one is given (``nav_msgs/OccupancyGrid`` in
  the odometry frame), else accumulated from the scans in a square window
  that follows the robot: log-odds per cell, raised by a return, lowered by a
  beam passing through, occupied above a threshold, so a return that stays
  put (a wall) becomes map and a person walking by does not;
- visibility Y(t): the cells the newest scan's beams cross, up to their
  return (or the sensor's range when they returned nothing);
- laser hits: the newest scan's returns, in ``W``;
- people: the tracks topic when one is given, else the ``people_source``
  seam (``drivers.ros.people``: a callable from a ``ScanFrame``, the scan's
  time, returns, laser position, grid and map before the scan, to
  ``HumanTrack``s); by default the lidar people tracker
  (``drivers.ros.people.TrackerPeople``), ``no_people`` for nobody. The
  returns a track from the seam explains (within its radius plus
  ``TRACK_MARGIN_M``, the planner's own test) do not raise the accumulated
  map, so a tracked person who stands still stays a person and does not turn
  into map; every other return does, and stays a laser hit the planner keeps
  clear of, so a person the tracker misses is never free space.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from drivers.ros.messages import MapMsg, MessageError, Odom, People, Scan
from drivers.ros.people import PeopleSource, ScanFrame, TrackerPeople, no_people
from planner.state import GridSpec, HumanTrack, Observation, RobotState

__all__ = ["BuilderConfig", "NotReady", "ObservationBuilder", "PeopleSource", "ScanFrame", "no_people"]

#: spacing and span of track histories [s] (as the simulator's)
HISTORY_DT_S = 0.1
HISTORY_S = 3.2
#: a track not updated for this long is dropped [s]
TRACK_TIMEOUT_S = 0.5
#: nearest-neighbour gate of the ``PoseArray`` association [m]
ASSOCIATION_GATE_M = 1.0
#: a return this much farther than a track's radius from its centre is not that track's [m]
#: (``planner.mapping.unexplained_laser``'s margin)
TRACK_MARGIN_M = 0.25
#: log-odds of a return, of a beam passing through, clamp and occupied threshold
L_HIT, L_MISS, L_MIN, L_MAX, L_OCCUPIED = 0.7, 0.4, -2.0, 3.5, 2.0


class NotReady(RuntimeError):
    """No observation yet: odometry or a scan has not arrived."""


@dataclass(frozen=True)
class BuilderConfig:
    """Geometry of the observation.

    Attributes:
        odom_frame, base_frame, laser_frame: frame names (tracks may come in any of them).
        map_size_m, resolution_m: the accumulated map window's side and cell size [m].
        laser_pose: ``(x, y, yaw)`` of the laser in the base frame [m, rad].
        robot_radius_m, v_max_mps: copied into every observation.
    """

    odom_frame: str = "odom"
    base_frame: str = "base_link"
    laser_frame: str = "laser"
    map_size_m: float = 30.0
    resolution_m: float = 0.1
    laser_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    robot_radius_m: float = 0.3
    v_max_mps: float = 1.5


@dataclass
class _Track:
    track_id: int
    times: deque[float] = field(default_factory=lambda: deque(maxlen=128))
    xy: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=128))
    velocity: tuple[float, float] = (math.nan, math.nan)


def _pose_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


class ObservationBuilder:
    """Accumulates messages and builds the planner's observation from them (module docstring).

    Args:
        config: frames and geometry.
        people_source: people from scans when no tracks topic feeds ``add_people``
            (None: a lidar tracker of its own, ``TrackerPeople``; ``no_people``: nobody).
    """

    def __init__(self, config: BuilderConfig | None = None, people_source: PeopleSource | None = None) -> None:
        self.config = config or BuilderConfig()
        self.people_source: PeopleSource = TrackerPeople() if people_source is None else people_source
        self.epoch_s: float | None = None
        self._odoms: deque[Odom] = deque(maxlen=64)
        self._scan: Scan | None = None
        self._laser_W = np.zeros((0, 2))
        self._map_from_topic = False
        res = self.config.resolution_m
        n = max(8, int(round(self.config.map_size_m / res)))
        self._grid = GridSpec(-0.5 * n * res, -0.5 * n * res, res, n, n)
        self._logodds = np.zeros((n, n), dtype=np.float32)
        self._static = np.zeros((n, n), dtype=bool)
        self._visible = np.zeros((n, n), dtype=bool)
        self._tracks: dict[int, _Track] = {}
        self._keys: dict[str, int] = {}
        self._scan_tracks: tuple[HumanTrack, ...] = ()
        self._people_topic = False
        self._next_id = 1
        self.scans = 0

    # -- time --------------------------------------------------------------------
    def rel(self, stamp_s: float) -> float:
        """``stamp_s`` on the observation clock (seconds since the first message)."""
        if self.epoch_s is None:
            self.epoch_s = stamp_s
        return stamp_s - self.epoch_s

    @property
    def ready(self) -> bool:
        return bool(self._odoms) and self._scan is not None

    # -- messages in -------------------------------------------------------------
    def add_odom(self, odom: Odom) -> None:
        self.rel(odom.stamp_s)
        self._odoms.append(odom)

    def _pose_at(self, stamp_s: float) -> Odom:
        """The newest odometry not after ``stamp_s`` (the oldest kept when all are later)."""
        if not self._odoms:
            raise NotReady("no odometry yet")
        best = self._odoms[0]
        for odom in self._odoms:
            if odom.stamp_s <= stamp_s + 1e-6:
                best = odom
        return best

    def discontinuity(self) -> None:
        """Forget the odometry, scan and lidar tracks kept so far (after a clock jump: their stamps
        no longer compare)."""
        self._odoms.clear()
        self._scan = None
        self._scan_tracks = ()
        if isinstance(self.people_source, TrackerPeople):
            self.people_source.reset()

    def add_map(self, msg: MapMsg) -> None:
        """Use a map message as the static map from now on (it replaces the accumulated one)."""
        self._map_from_topic = True
        self._grid = msg.grid
        self._static = msg.occupied.copy()
        self._visible = np.zeros_like(self._static)

    def add_scan(self, scan: Scan) -> None:
        """Integrate one scan: map, visibility, laser hits and (without a tracks topic) people.

        Raises: NotReady before any odometry.
        """
        t = self.rel(scan.stamp_s)
        pose = self._pose_at(scan.stamp_s)
        lx, ly, lyaw = self.config.laser_pose
        laser = _pose_matrix(pose.x_m, pose.y_m, pose.yaw_rad) @ _pose_matrix(lx, ly, lyaw)
        origin = laser[:2, 2].copy()
        yaw = math.atan2(laser[1, 0], laser[0, 0])
        if not self._map_from_topic:
            self._follow(origin)
        hits = scan.hits
        angles = scan.angles_rad + yaw
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        half = 0.5 * self.config.map_size_m if not self._map_from_topic else math.inf
        lengths = np.minimum(np.where(hits, scan.ranges_m, scan.range_max_m), min(scan.range_max_m, half))
        points = origin + dirs[hits] * scan.ranges_m[hits, None]
        seen, passed = self._cast(origin, dirs, lengths)
        hit_cells = self._cells(points)
        if not self._people_topic:  # people first, on the map before this scan
            self._scan_tracks = tuple(self.people_source(ScanFrame(
                time_s=t, origin_W=origin, points_W=points, grid=self._grid, static_occupied=self._static,
                range_max_m=float(scan.range_max_m))))
        if not self._map_from_topic:
            lo = self._logodds.reshape(-1)
            miss = np.zeros(lo.shape, dtype=bool)  # each cell once per scan, however many beams cross it
            miss[passed] = True
            miss[hit_cells] = False
            lo[miss] -= L_MISS
            lo[self._cells(_untracked(points, self._scan_tracks))] += L_HIT
            np.clip(lo, L_MIN, L_MAX, out=lo)
        visible = np.zeros(self._grid.rows * self._grid.cols, dtype=bool)
        visible[seen] = True
        visible[hit_cells] = True
        self._visible = visible.reshape(self._grid.rows, self._grid.cols)
        if not self._map_from_topic:
            self._static = self._logodds > L_OCCUPIED
        self._scan, self._laser_W = scan, points
        self.scans += 1

    def add_people(self, msg: People) -> None:
        """Update the person tracks from a tracks message (frame: odometry, base or laser).

        Raises: MessageError for a frame that is none of those; NotReady for a
        base or laser frame before any odometry.
        """
        self._people_topic = True
        self._scan_tracks = ()  # the topic's tracks from now on, for the map too
        t = self.rel(msg.stamp_s)
        frame = msg.frame.lstrip("/")
        if frame == self.config.odom_frame:
            to_w = np.eye(3)
        elif frame in (self.config.base_frame, self.config.laser_frame):
            pose = self._pose_at(msg.stamp_s)
            to_w = _pose_matrix(pose.x_m, pose.y_m, pose.yaw_rad)
            if frame == self.config.laser_frame:
                to_w = to_w @ _pose_matrix(*self.config.laser_pose)
        else:
            raise MessageError(f"person tracks in frame {msg.frame!r}, not "
                               f"{self.config.odom_frame!r}, {self.config.base_frame!r} or {self.config.laser_frame!r}")
        rot = to_w[:2, :2]
        claimed: set[int] = set()
        for person in msg.people:
            xy = to_w[:2, :2] @ np.array([person.x_m, person.y_m]) + to_w[:2, 2]
            track = self._track_for(person.key, xy, t, claimed)
            claimed.add(track.track_id)
            if track.times and t <= track.times[-1]:
                continue  # an old message: nothing new about this person
            track.times.append(t)
            track.xy.append((float(xy[0]), float(xy[1])))
            if math.isfinite(person.vx_mps) and math.isfinite(person.vy_mps):
                v = rot @ np.array([person.vx_mps, person.vy_mps])
                track.velocity = (float(v[0]), float(v[1]))
            else:
                track.velocity = self._finite_difference(track)

    # -- observation out -----------------------------------------------------------
    def build(self, goal_W: np.ndarray | None = None, time_s: float | None = None) -> Observation:
        """The observation from everything added so far.

        Args:
            goal_W: the mission's goal in ``W`` (None: no mission).
            time_s: the observation time; default: the newest odometry's.

        Raises: NotReady before the first odometry and scan.
        """
        if not self.ready:
            raise NotReady("no odometry yet" if not self._odoms else "no laser scan yet")
        odom = self._odoms[-1]
        now = self.rel(odom.stamp_s) if time_s is None else time_s
        robot = RobotState(odom.x_m, odom.y_m, odom.yaw_rad, odom.v_mps, odom.omega_radps)
        return Observation(
            time_s=float(now), robot=robot, goal_W=None if goal_W is None else np.asarray(goal_W, dtype=float),
            tracks=self.tracks(now), grid=self._grid, static_occupied=self._static.copy(),
            visible=self._visible.copy(), laser_W=self._laser_W.copy(),
            robot_radius_m=self.config.robot_radius_m, v_max_mps=self.config.v_max_mps,
        )

    def tracks(self, now_s: float) -> tuple[HumanTrack, ...]:
        """The people seen within ``TRACK_TIMEOUT_S`` of ``now_s``."""
        if not self._people_topic:
            return self._scan_tracks
        out = []
        for track in sorted(self._tracks.values(), key=lambda tr: tr.track_id):
            if not track.times or now_s - track.times[-1] > TRACK_TIMEOUT_S:
                continue
            vx, vy = track.velocity
            velocity = np.array([vx, vy]) if math.isfinite(vx) and math.isfinite(vy) else np.zeros(2)
            history = self._history(track)
            out.append(HumanTrack(track_id=track.track_id, position_W=history[-1].copy(), velocity_W=velocity,
                                  history_W=history, history_dt_s=HISTORY_DT_S))
        return tuple(out)

    # -- internals ---------------------------------------------------------------
    def _track_for(self, key: str | None, xy: np.ndarray, t: float, claimed: set[int]) -> _Track:
        if key is not None:
            if key not in self._keys:
                self._keys[key] = self._new_id()
            tid = self._keys[key]
            return self._tracks.setdefault(tid, _Track(tid))
        best, best_d = None, ASSOCIATION_GATE_M
        for track in self._tracks.values():
            if track.track_id in claimed or not track.times or t - track.times[-1] > TRACK_TIMEOUT_S:
                continue
            d = float(np.hypot(*(np.asarray(track.xy[-1]) - xy)))
            if d < best_d:
                best, best_d = track, d
        if best is not None:
            return best
        tid = self._new_id()
        return self._tracks.setdefault(tid, _Track(tid))

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    @staticmethod
    def _finite_difference(track: _Track) -> tuple[float, float]:
        t_new = track.times[-1]
        for t_old, xy_old in zip(reversed(track.times), reversed(track.xy), strict=True):
            if t_new - t_old >= 0.2:
                dt = t_new - t_old
                return ((track.xy[-1][0] - xy_old[0]) / dt, (track.xy[-1][1] - xy_old[1]) / dt)
        return (0.0, 0.0)

    @staticmethod
    def _history(track: _Track) -> np.ndarray:
        t = np.asarray(track.times)
        xy = np.asarray(track.xy)
        k = np.arange(int(round(HISTORY_S / HISTORY_DT_S)), -1, -1)
        query = t[-1] - k * HISTORY_DT_S
        query = query[query >= t[0] - 1e-9]
        hist = np.stack([np.interp(query, t, xy[:, 0]), np.interp(query, t, xy[:, 1])], axis=1)
        hist[-1] = xy[-1]
        return hist

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        """Flat indices of the grid cells holding ``xy``, unique (points off the grid dropped)."""
        g = self._grid
        row, col = g.world_to_cell(xy)
        inside = (row >= 0) & (row < g.rows) & (col >= 0) & (col < g.cols)
        return np.unique(row[inside] * g.cols + col[inside])

    def _cast(self, origin: np.ndarray, dirs: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cells each beam crosses (seen) and those short of its return (passed), flat indices.

        Each beam is sampled every half cell up to its own length only; the indices may repeat.
        """
        g = self._grid
        step = 0.5 * g.resolution_m
        if len(lengths) == 0 or not np.isfinite(lengths).all():
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        counts = np.ceil(np.maximum(lengths, 0.0) / step).astype(np.int64)
        beam = np.repeat(np.arange(len(lengths)), counts)
        starts = np.cumsum(counts) - counts
        s = (np.arange(int(counts.sum())) - starts[beam] + 0.5) * step
        inside_beam = s < lengths[beam]
        col = np.floor((origin[0] + dirs[beam, 0] * s - g.origin_x_m) / g.resolution_m).astype(np.int64)
        row = np.floor((origin[1] + dirs[beam, 1] * s - g.origin_y_m) / g.resolution_m).astype(np.int64)
        ok = inside_beam & (row >= 0) & (row < g.rows) & (col >= 0) & (col < g.cols)
        flat = row * g.cols + col
        short = ok & (s < lengths[beam] - g.resolution_m)
        return flat[ok], flat[short]

    def _follow(self, origin: np.ndarray) -> None:
        """Re-centre the map window when the robot nears its edge (the map moves along)."""
        g = self._grid
        size = g.cols * g.resolution_m
        lo = np.array([g.origin_x_m, g.origin_y_m])
        margin = 0.25 * size
        if np.all(origin - lo > margin) and np.all(lo + size - origin > margin):
            return
        shift = np.round((origin - 0.5 * size - lo) / g.resolution_m).astype(int)  # cells (x, y)
        new = GridSpec(g.origin_x_m + shift[0] * g.resolution_m, g.origin_y_m + shift[1] * g.resolution_m,
                       g.resolution_m, g.rows, g.cols)
        self._logodds = _shifted(self._logodds, int(shift[1]), int(shift[0]), 0.0)
        self._static = self._logodds > L_OCCUPIED
        self._visible = _shifted(self._visible, int(shift[1]), int(shift[0]), False)
        self._grid = new


def _untracked(points_W: np.ndarray, tracks: tuple[HumanTrack, ...]) -> np.ndarray:
    """The returns ``(K, 2)`` no track explains (farther than radius + ``TRACK_MARGIN_M`` from each)."""
    if not tracks or not len(points_W):
        return points_W
    centres = np.array([tr.position_W for tr in tracks], dtype=float)
    radii = np.array([tr.radius_m for tr in tracks], dtype=float) + TRACK_MARGIN_M
    d2 = ((points_W[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    out: np.ndarray = points_W[np.all(d2 > radii[None, :] ** 2, axis=1)]
    return out


def _shifted(a: np.ndarray, drow: int, dcol: int, fill: float | bool) -> np.ndarray:
    """``a`` seen from a grid moved by ``(drow, dcol)`` cells; new cells get ``fill``."""
    out = np.full_like(a, fill)
    rows, cols = a.shape
    src_r = slice(max(drow, 0), rows + min(drow, 0))
    dst_r = slice(max(-drow, 0), rows + min(-drow, 0))
    src_c = slice(max(dcol, 0), cols + min(dcol, 0))
    dst_c = slice(max(-dcol, 0), cols + min(-dcol, 0))
    if src_r.start < src_r.stop and src_c.start < src_c.stop:
        out[dst_r, dst_c] = a[src_r, src_c]
    return out
