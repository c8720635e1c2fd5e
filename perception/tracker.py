"""Multi-person tracking: constant-velocity Kalman filters, Hungarian association, birth, coasting, death.

Each scan's detections are matched to the tracks' predicted positions by
``scipy.optimize.linear_sum_assignment`` on their distances, within a gate
that widens the longer a track went unseen. A detection no track takes starts
a tentative track; a tentative track is confirmed (and gets its id) after
``confirm_hits`` hits, and dies once it has missed more than
``tentative_max_misses`` scans, so a one-scan false positive never becomes a
person. A confirmed track that misses coasts on its velocity: through an
occlusion it lives up to ``max_coast_s`` from its last hit or from when the
scan last showed its place hidden, and at most ``max_hidden_s``, and keeps its id when the person
reappears; when the scan shows its place empty (the rays across the body's
place reach past it) for ``clear_kill_s`` it dies sooner. Confirmed tracks
are emitted as the planner's ``HumanTrack`` while their last hit is at most
``emit_coast_s`` old, so a missed scan or two does not drop a person; a
coasting track whose place the scan shows hidden (every ray across it ends
short of the body) or beyond the scanner's range is kept but not emitted:
the planner's own occlusion reasoning covers what no ray reaches.

A coasting track is kept in the shadows (``perception.occlusion``): when its
predicted place shows empty but a place up to ``shadow_search_m`` across its
line of sight is hidden, it moves there (the person went behind something,
the prediction drifted out of the shadow) and loses the velocity that carried
it out. While it is hidden behind another confirmed track that moves
(``hold_occluder_offset``), its velocity across the occluder's motion is the
occluder's (it keeps its offset across the lane, a walker behind another in
a platoon), and it is re-associated inside a gate stretched along that motion
(up to ``lane_gate_max_m``) and ``gate_m`` across it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.kalman import ConstantVelocityKF
from perception.occlusion import ScanPolar, places, shadow_place
from planner.state import HumanTrack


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
        shadow_search_m: a coasting track whose place shows empty moves to the nearest hidden
            place this far across its line of sight, if there is one [m] (0: off).
        hold_occluder_offset: a track hidden behind a moving confirmed track takes the
            occluder's velocity across its motion, and is gated along it.
        occluder_min_speed_mps: an occluder slower than this has no motion to follow [m/s].
        lane_gate_max_m: the widest gate along an occluder's motion [m].
    """

    gate_m: float = 0.8
    gate_growth_mps: float = 1.0
    gate_max_m: float = 1.6
    confirm_hits: int = 3
    tentative_max_misses: int = 1
    max_coast_s: float = 2.0
    max_hidden_s: float = 10.0
    clear_kill_s: float = 0.25
    emit_coast_s: float = 0.3
    radius_m: float = 0.25
    lidar_range_m: float = 8.0
    history_dt_s: float = 0.1
    history_s: float = 3.2
    accel_std_mps2: float = 2.0
    measurement_std_m: float = 0.08
    partial_std_m: float = 0.3
    shadow_search_m: float = 0.6
    hold_occluder_offset: bool = True
    occluder_min_speed_mps: float = 0.3
    lane_gate_max_m: float = 2.4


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
    hidden_s: float | None = None
    lane_W: np.ndarray | None = None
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
        polar = None if scan is None else ScanPolar.of(scan.sensor_W, scan.points_W)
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
            tr.hidden_s = None
            tr.lane_W = None
            if tr.track_id is None and tr.hits >= p.confirm_hits:
                tr.track_id = self._next_id
                self._next_id += 1
        hit = set(matched_tracks)
        seen = [tr for i, tr in enumerate(self._tracks) if i in hit and tr.track_id is not None]
        keep: list[_Track] = []
        for i, tr in enumerate(self._tracks):
            if i not in hit and not self._survives_miss(tr, t, polar, seen):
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
        grown = np.array([p.gate_m + p.gate_growth_mps * (t - tr.last_hit_s) for tr in self._tracks])
        inside = dist <= np.minimum(grown, p.gate_max_m)[:, None]
        for i, tr in enumerate(self._tracks):
            if tr.lane_W is not None:
                # Hidden behind a moving body: a gate stretched along its motion, gate_m across it.
                rel = dets - pred[i]
                along = rel @ tr.lane_W / min(grown[i], p.lane_gate_max_m)
                across = rel @ np.array([-tr.lane_W[1], tr.lane_W[0]]) / p.gate_m
                inside[i] = along**2 + across**2 <= 1.0
        # Confirmed tracks win a contested detection: a small penalty on tentative ones.
        penalty = np.array([0.0 if tr.track_id is not None else 0.05 for tr in self._tracks])
        cost = np.where(inside, dist + penalty[:, None], 1e6)
        rows, cols = linear_sum_assignment(cost)
        ok = inside[rows, cols]
        return [int(r) for r in rows[ok]], [int(c) for c in cols[ok]]

    def _survives_miss(self, tr: _Track, t: float, scan: ScanPolar | None, seen: list[_Track]) -> bool:
        """Count a missed scan against a track; whether it lives on (``seen``: the confirmed tracks hit)."""
        p = self.params
        tr.misses += 1
        if tr.track_id is None:
            return tr.misses <= p.tentative_max_misses
        place = "unknown" if scan is None else places(scan, tr.kf.x[None, :2], p.radius_m, p.lidar_range_m)[0]
        if place == "empty" and scan is not None:
            shadow = shadow_place(scan, tr.kf.x[:2], p.radius_m, p.lidar_range_m, p.shadow_search_m)
            if shadow is not None:
                _move_into_shadow(tr.kf, shadow)
                place = "hidden"
        tr.hidden = place in ("hidden", "beyond")
        tr.lane_W = None
        if tr.hidden:
            tr.hidden_s = t
            if place == "hidden" and scan is not None and p.hold_occluder_offset:
                tr.lane_W = self._follow_occluder(tr, scan, seen)
        # In view, a track lives max_coast_s from its last hit or, after hiding, from when it
        # was last hidden (a person stepping out is not yet detected); at most max_hidden_s.
        in_view_s = t - max(tr.last_hit_s, -np.inf if tr.hidden_s is None else tr.hidden_s)
        if t - tr.last_hit_s > p.max_hidden_s + 1e-9 or (not tr.hidden and in_view_s > p.max_coast_s + 1e-9):
            return False
        if place == "empty":
            if tr.clear_since_s is None:
                tr.clear_since_s = t
            return t - tr.clear_since_s < p.clear_kill_s - 1e-9
        tr.clear_since_s = None
        return True

    def _follow_occluder(self, tr: _Track, scan: ScanPolar, seen: list[_Track]) -> np.ndarray | None:
        """Give a hidden track its moving occluder's velocity across the occluder's motion.

        The occluder is the confirmed track hit in this scan that is nearer the scanner and
        whose body overlaps ``tr``'s in bearing, the nearest in bearing. Returns the unit
        direction ``(2,)`` of its motion (None: no occluder, or one slower than
        ``occluder_min_speed_mps``; ``tr`` is then unchanged).
        """
        p = self.params
        rel = tr.kf.x[:2] - scan.sensor_W
        d = float(np.hypot(*rel))
        if d <= p.radius_m:
            return None
        best: tuple[float, _Track] | None = None
        for other in seen:
            orel = other.kf.x[:2] - scan.sensor_W
            od = float(np.hypot(*orel))
            if not p.radius_m < od < d:
                continue
            sep = abs((float(np.arctan2(orel[1], orel[0]) - np.arctan2(rel[1], rel[0])) + np.pi) % (2 * np.pi) - np.pi)
            if sep <= float(np.arcsin(p.radius_m / od) + np.arcsin(p.radius_m / d)) and (best is None or sep < best[0]):
                best = (sep, other)
        if best is None:
            return None
        v_occ = best[1].kf.x[2:]
        speed = float(np.hypot(*v_occ))
        if speed < p.occluder_min_speed_mps:
            return None
        lane = v_occ / speed
        normal = np.array([-lane[1], lane[0]])
        v = tr.kf.x[2:]
        tr.kf.x[2:] = float(v @ lane) * lane + float(v_occ @ normal) * normal
        return lane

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


def _move_into_shadow(kf: ConstantVelocityKF, shadow_W: np.ndarray) -> None:
    """Move a filter's position to ``shadow_W`` ``(2,)`` [m] and drop its velocity out of the shadow."""
    inward = np.asarray(shadow_W, dtype=float) - kf.x[:2]
    norm = float(np.hypot(*inward))
    if norm > 0.0:
        out = -float(kf.x[2:] @ inward) / norm
        if out > 0.0:
            kf.x[2:] += out * inward / norm
    kf.x[:2] = shadow_W
