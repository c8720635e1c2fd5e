"""Multi-person tracking: constant-velocity Kalman filters, Hungarian association, birth, coasting, death.

Each scan's detections are matched to the tracks' predicted positions by
``scipy.optimize.linear_sum_assignment`` on their distances, within a gate
that widens the longer a track went unseen. A detection no track takes starts
a tentative track; a tentative track is confirmed (and gets its id) after
``confirm_hits`` hits, and dies once it has missed more than
``tentative_max_misses`` scans, so a one-scan false positive never becomes a
person. A confirmed track that misses coasts on its velocity: through an
occlusion it lives up to ``max_coast_s`` (``max_hidden_s`` while the scan
shows its place hidden) and keeps its id when the person
reappears; when the scan shows its place empty (the rays across the body's
place reach past it) for ``clear_kill_s`` it dies sooner. Confirmed tracks
are emitted as the planner's ``HumanTrack`` while their last hit is at most
``emit_coast_s`` old, so a missed scan or two does not drop a person; a
coasting track whose place the scan shows hidden (every ray across it ends
short of the body) or beyond the scanner's range is kept but not emitted:
the planner's own occlusion reasoning covers what no ray reaches.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.kalman import ConstantVelocityKF
from planner.state import HumanTrack

#: a return this much nearer than a body's front hides the body [m]
HIDDEN_MARGIN_M = 0.15


@dataclass(frozen=True)
class TrackerParams:
    """Association, lifetime and output settings.

    Attributes:
        gate_m: largest match distance for a track seen in the last scan [m].
        gate_growth_mps: the gate widens this much per second unseen [m/s].
        gate_max_m: the widest gate [m].
        confirm_hits: hits that confirm a tentative track.
        tentative_max_misses: misses a tentative track survives.
        max_coast_s: a confirmed track unseen this long dies [s] ...
        max_hidden_s: ... unless the scan shows its place hidden or out of range: then it lives
            this long [s].
        clear_kill_s: a confirmed track whose place the scan shows empty this long dies [s].
        emit_coast_s: confirmed tracks unseen longer than this are kept but not emitted [s].
        radius_m: body radius of emitted tracks [m].
        lidar_range_m: the scanner's range (places beyond it are never shown empty) [m].
        history_dt_s: spacing of emitted histories [s].
        history_s: span of emitted histories [s].
        accel_std_mps2: Kalman process noise [m/s^2].
        measurement_std_m: Kalman measurement noise [m].
        partial_std_m: measurement noise of a partial view (a body half hidden, few returns) [m].
    """

    gate_m: float = 0.8
    gate_growth_mps: float = 1.0
    gate_max_m: float = 1.6
    confirm_hits: int = 3
    tentative_max_misses: int = 1
    max_coast_s: float = 2.0
    max_hidden_s: float = 6.0
    clear_kill_s: float = 0.25
    emit_coast_s: float = 0.3
    radius_m: float = 0.25
    lidar_range_m: float = 8.0
    history_dt_s: float = 0.1
    history_s: float = 3.2
    accel_std_mps2: float = 2.0
    measurement_std_m: float = 0.08
    partial_std_m: float = 0.3


@dataclass(frozen=True)
class ScanView:
    """What one scan shows, for telling an occluded track from one whose place is empty.

    Attributes:
        sensor_W: ``(2,)`` [m] the scanner's position.
        points_W: ``(N, 2)`` [m] every return of the scan.
    """

    sensor_W: np.ndarray
    points_W: np.ndarray


@dataclass
class _Track:
    kf: ConstantVelocityKF
    first_s: float
    last_hit_s: float
    hits: int = 1
    misses: int = 0
    clear_since_s: float | None = None
    hidden: bool = False
    track_id: int | None = None
    times: list[float] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)


class LidarTracker:
    """Tracks people from per-scan detections and emits confirmed ones as ``HumanTrack``s.

    Args:
        params: tracker settings (None: defaults).
    """

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._tracks: list[_Track] = []
        self._next_id = 1
        self.time_s: float | None = None

    def reset(self) -> None:
        """Forget every track (ids restart at 1)."""
        self._tracks = []
        self._next_id = 1
        self.time_s = None

    @property
    def confirmed_count(self) -> int:
        """Confirmed tracks alive, emitted or coasting."""
        return sum(1 for t in self._tracks if t.track_id is not None)

    @property
    def tentative_count(self) -> int:
        """Tentative tracks alive."""
        return sum(1 for t in self._tracks if t.track_id is None)

    def update(
        self,
        time_s: float,
        detections_W: np.ndarray,
        scan: ScanView | None = None,
        partial: np.ndarray | None = None,
    ) -> tuple[HumanTrack, ...]:
        """Fuse one scan's detections and return the tracks to emit.

        Args:
            time_s: the scan's time [s]; a time not after the last one is fused at the last time.
            detections_W: ``(D, 2)`` [m] detected body centres.
            scan: the scan itself, so that coasting tracks whose place it shows empty die
                (None: tracks only coast).
            partial: ``(D,)`` bool, detections that see only part of a body: fused with
                ``partial_std_m`` (None: none).
        """
        p = self.params
        t = float(time_s) if self.time_s is None else max(float(time_s), self.time_s)
        self.time_s = t
        dets = np.asarray(detections_W, dtype=float).reshape(-1, 2)
        weak = np.zeros(len(dets), dtype=bool) if partial is None else np.asarray(partial, dtype=bool).reshape(-1)
        for tr in self._tracks:
            tr.kf.predict(t)
        matched_tracks, matched_dets = self._associate(t, dets)
        for ti, di in zip(matched_tracks, matched_dets, strict=True):
            tr = self._tracks[ti]
            tr.kf.update(dets[di], p.partial_std_m if weak[di] else None)
            tr.hits += 1
            tr.last_hit_s = t
            tr.clear_since_s = None
            tr.hidden = False
            if tr.track_id is None and tr.hits >= p.confirm_hits:
                tr.track_id = self._next_id
                self._next_id += 1
        hit = set(matched_tracks)
        keep: list[_Track] = []
        for i, tr in enumerate(self._tracks):
            if i not in hit and not self._survives_miss(tr, t, scan):
                continue
            keep.append(tr)
        for di in sorted(set(range(len(dets))) - set(matched_dets)):
            keep.append(_Track(
                kf=ConstantVelocityKF(dets[di], t, p.accel_std_mps2, p.measurement_std_m),
                first_s=t, last_hit_s=t,
            ))
        self._tracks = keep
        for tr in keep:
            tr.times.append(t)
            tr.points.append(tr.kf.position_W)
            horizon = t - p.history_s - 2 * p.history_dt_s
            while len(tr.times) > 2 and tr.times[1] < horizon:
                tr.times.pop(0)
                tr.points.pop(0)
        return self.tracks()

    def tracks(self, at_time_s: float | None = None) -> tuple[HumanTrack, ...]:
        """The confirmed tracks seen within ``emit_coast_s`` of the last update, by id.

        Args:
            at_time_s: the time the tracks are for [s]: each is predicted forward to it on its
                filter's constant velocity (position and the newest history samples), e.g. the
                observation's time when the detections arrive late (None, or a time not after the
                last update: as of the last update).
        """
        p = self.params
        if self.time_s is None:
            return ()
        t = self.time_s
        at = t if at_time_s is None else max(float(at_time_s), t)
        out = [self._emit(tr, at) for tr in self._tracks
               if tr.track_id is not None and not tr.hidden and t - tr.last_hit_s <= p.emit_coast_s + 1e-9]
        return tuple(sorted(out, key=lambda h: h.track_id))

    def _associate(self, t: float, dets: np.ndarray) -> tuple[list[int], list[int]]:
        """Matched ``(track indices, detection indices)`` within each track's gate."""
        p = self.params
        if not self._tracks or not len(dets):
            return [], []
        pred = np.array([tr.kf.position_W for tr in self._tracks])
        dist = np.hypot(*(pred[:, None, :] - dets[None, :, :]).transpose(2, 0, 1))
        gates = np.array([min(p.gate_m + p.gate_growth_mps * (t - tr.last_hit_s), p.gate_max_m) for tr in self._tracks])
        # Confirmed tracks win a contested detection: a small penalty on tentative ones.
        penalty = np.array([0.0 if tr.track_id is not None else 0.05 for tr in self._tracks])
        inside = dist <= gates[:, None]
        cost = np.where(inside, dist + penalty[:, None], 1e6)
        rows, cols = linear_sum_assignment(cost)
        ok = inside[rows, cols]
        return [int(r) for r in rows[ok]], [int(c) for c in cols[ok]]

    def _survives_miss(self, tr: _Track, t: float, scan: ScanView | None) -> bool:
        """Count a missed scan against a track; whether it lives on."""
        p = self.params
        tr.misses += 1
        if tr.track_id is None:
            return tr.misses <= p.tentative_max_misses
        place = "unknown" if scan is None else self._place(tr.kf.position_W, scan)
        tr.hidden = place in ("hidden", "beyond")
        if t - tr.last_hit_s > (p.max_hidden_s if tr.hidden else p.max_coast_s) + 1e-9:
            return False
        if place == "empty":
            if tr.clear_since_s is None:
                tr.clear_since_s = t
            return t - tr.clear_since_s < p.clear_kill_s - 1e-9
        tr.clear_since_s = None
        return True

    def _place(self, xy_W: np.ndarray, scan: ScanView) -> str:
        """What the rays across a body at ``xy_W`` show: ``"empty"`` (all reach past it), ``"hidden"``
        (all end short of it), ``"beyond"`` (out of the scanner's range), ``"unknown"`` (at the
        scanner) or ``"seen"`` (something is there)."""
        p = self.params
        rel = xy_W - np.asarray(scan.sensor_W, dtype=float)
        d = float(np.hypot(*rel))
        if d + p.radius_m >= p.lidar_range_m:
            return "beyond"
        if d <= p.radius_m:
            return "unknown"
        half = 0.5 * float(np.arcsin(p.radius_m / d))
        pts = np.asarray(scan.points_W, dtype=float).reshape(-1, 2) - np.asarray(scan.sensor_W, dtype=float)
        bearing = np.arctan2(pts[:, 1], pts[:, 0])
        off = (bearing - np.arctan2(rel[1], rel[0]) + np.pi) % (2 * np.pi) - np.pi
        ranges = np.hypot(pts[np.abs(off) <= half, 0], pts[np.abs(off) <= half, 1])
        if np.all(ranges > d + p.radius_m):
            return "empty"
        if np.all(ranges < d - p.radius_m - HIDDEN_MARGIN_M):
            return "hidden"
        return "seen"

    def _emit(self, tr: _Track, t: float) -> HumanTrack:
        """``tr`` as a ``HumanTrack`` at time ``t`` (not before its filter's), predicted forward to it."""
        p = self.params
        assert tr.track_id is not None
        k = np.arange(int(round(p.history_s / p.history_dt_s)), -1, -1)
        query = t - k * p.history_dt_s
        query = query[query >= tr.first_s - 1e-9]
        pos = tr.kf.predicted(t)
        times = np.array([*tr.times, t]) if t > tr.kf.time_s else np.array(tr.times)
        pts = np.array([*tr.points, pos]) if t > tr.kf.time_s else np.array(tr.points)
        hist = np.stack([np.interp(query, times, pts[:, 0]), np.interp(query, times, pts[:, 1])], axis=1)
        hist[-1] = pos
        vel = tr.kf.velocity_W
        for a in (hist, pos, vel):
            a.flags.writeable = False
        return HumanTrack(track_id=tr.track_id, position_W=pos, velocity_W=vel, history_W=hist,
                          history_dt_s=p.history_dt_s, radius_m=p.radius_m)
