"""Occlusion reasoning: what a scan shows at a body's place, and tracks kept in the shadows they went into."""

from __future__ import annotations

import numpy as np

from perception import LidarTracker, ScanView, TrackerParams
from perception.occlusion import ScanPolar, places, shadow_place
from sim.world import Box
from tests.perception.scenes import DT_S, hallway, run_scene

SENSOR_W = np.zeros(2)


def _scan(blocker_W: np.ndarray, rays: int = 1440) -> np.ndarray:
    """Returns ``(N, 2)`` of a scan from the origin: a wall at x = 6 m ahead, a 0.25 m body at ``blocker_W``."""
    angles = np.linspace(-np.pi, np.pi, rays, endpoint=False)
    out = []
    for a in angles:
        u = np.array([np.cos(a), np.sin(a)])
        ranges = [6.0 / u[0]] if u[0] > 1e-6 else []
        along = float(blocker_W @ u)
        miss2 = float(blocker_W @ blocker_W) - along * along
        if along > 0 and miss2 < 0.25**2:
            ranges.append(along - np.sqrt(0.25**2 - miss2))
        if ranges and min(ranges) <= 8.0:
            out.append(min(ranges) * u)
    return np.array(out)


def test_a_scan_shows_a_place_empty_hidden_seen_or_beyond() -> None:
    scan = ScanPolar.of(SENSOR_W, _scan(np.array([3.0, 0.0])))
    bodies = np.array([[5.0, 0.0], [4.0, 1.5], [5.85, 1.0], [9.0, 0.0], [0.1, 0.0]])
    assert places(scan, bodies, 0.25, 8.0) == ["hidden", "empty", "seen", "beyond", "unknown"]


def test_the_shadow_nearest_a_body_is_found_across_its_line_of_sight() -> None:
    scan = ScanPolar.of(SENSOR_W, _scan(np.array([3.0, 0.0])))
    body = np.array([5.0, 0.45])  # just out of the blocker's shadow
    assert places(scan, body[None], 0.25, 8.0) == ["empty"]
    shadow = shadow_place(scan, body, 0.25, 8.0, max_shift_m=0.6)
    assert shadow is not None
    assert places(scan, shadow[None], 0.25, 8.0) == ["hidden"]
    # On the same circle around the scanner, nearer the blocker's line, a short step away.
    assert abs(float(np.hypot(*shadow)) - float(np.hypot(*body))) < 1e-9
    assert 0.0 < float(shadow[1]) < float(body[1]) and float(np.hypot(*(shadow - body))) <= 0.6
    # No shadow within a short search, nor any at all far from the blocker.
    assert shadow_place(scan, body, 0.25, 8.0, max_shift_m=0.05) is None
    assert shadow_place(scan, np.array([4.0, 1.5]), 0.25, 8.0, max_shift_m=0.6) is None


def test_a_track_drifting_out_of_a_shadow_is_moved_back_into_it_and_keeps_its_id() -> None:
    # A track moving at 0.5 m/s across the line of sight goes behind a body at (3, 0) and
    # stays unseen; the scans show its predicted place empty once it drifts out of the shadow.
    scan = ScanView(SENSOR_W, _scan(np.array([3.0, 0.0])))
    blocker = np.array([[3.0, 0.0]])
    for params, survives in ((TrackerParams(), True), (TrackerParams(shadow_search_m=0.0), False)):
        tracker = LidarTracker(params)
        for k in range(8):  # seen at y 0.8 .. 0.45, beside the shadow
            tracker.update(k * DT_S, np.vstack([blocker, [[5.0, 0.8 - 0.05 * k]]]), scan)
        assert [t.track_id for t in tracker.tracks()] == [1, 2]
        for k in range(8, 48):  # 4 s unseen: coasting at -0.5 m/s would leave the shadow within 1.5 s
            tracker.update(k * DT_S, blocker, scan)
        assert tracker.confirmed_count == (2 if survives else 1)
        # The person comes out of the shadow on the side they went in.
        tracker.update(48 * DT_S, np.vstack([blocker, [[5.0, 0.35]]]), scan)
        ids = [t.track_id for t in tracker.tracks()]
        assert ids == ([1, 2] if survives else [1])


def test_a_person_hidden_for_eight_seconds_keeps_their_id() -> None:
    # A person stands in the shadow of a body at (3, 0) for 8 s (a platoon walker is hidden for
    # 6-8.5 s at a time in hallway-50), then is seen again where they were.
    scan = ScanView(SENSOR_W, _scan(np.array([3.0, 0.0])))
    blocker = np.array([[3.0, 0.0]])
    tracker = LidarTracker()
    for k in range(5):
        tracker.update(k * DT_S, np.vstack([blocker, [[5.0, 0.2]]]), scan)
    for k in range(5, 85):
        tracker.update(k * DT_S, blocker, scan)
    assert [t.track_id for t in tracker.tracks()] == [1]
    assert [t.track_id for t in tracker.update(85 * DT_S, np.vstack([blocker, [[5.0, 0.2]]]), scan)] == [1, 2]


def _behind_pillar(t: float) -> np.ndarray:
    """A walker crossing the hallway behind a pillar, standing in its shadow for 3 s, then going on."""
    if t < 2.8:
        y = 1.4 - 0.5 * t
    elif t < 5.8:
        y = 0.0
    else:
        y = max(-0.5 * (t - 5.8), -1.4)
    return np.array([[6.0, y]])


def test_a_walker_who_stops_behind_a_pillar_keeps_their_id_when_they_walk_on() -> None:
    frames = run_scene(hallway(Box(3.9, -0.4, 4.1, 0.4)), _behind_pillar, 100)
    ids = [tuple(t.track_id for t in f) for f in frames]
    hidden = [k for k, f in enumerate(ids) if not f and k > 2]
    assert (max(hidden) - min(hidden) + 1) * DT_S >= 4.0  # unseen for more than 4 s
    assert all(f == (1,) for f in ids[90:])
    assert {i for f in ids for i in f} == {1}


def _platoon(t: float) -> np.ndarray:
    """Two walkers at 0.4 m/s away from the robot, 1.5 m apart: the second steps in behind the first
    (t 1-3 s), walks hidden behind them, and steps out again (from 7 s)."""
    if t < 1.0:
        y = 0.8
    elif t < 3.0:
        y = 0.8 - 0.4 * (t - 1.0)
    elif t < 7.0:
        y = 0.0
    else:
        y = min(0.4 * (t - 7.0), 0.8)
    return np.array([[3.5 + 0.4 * t, 0.0], [5.0 + 0.4 * t, y]])


def test_a_walker_hidden_for_seconds_behind_another_keeps_their_id() -> None:
    frames = run_scene(hallway(), _platoon, 95)
    ids = [tuple(t.track_id for t in f) for f in frames]
    assert all(f == (1, 2) for f in ids[2:15])  # both in view, confirmed together
    hidden = [k for k, f in enumerate(ids) if f == (1,)]
    assert (max(hidden) - min(hidden) + 1) * DT_S >= 3.5
    assert all(f == (1, 2) for f in ids[88:])
    assert {i for f in ids for i in f} == {1, 2}

