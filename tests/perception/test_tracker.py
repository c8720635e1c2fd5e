"""The lidar tracker on scripted scenes: stable ids, coasting through occlusion, false positives, misses."""

from __future__ import annotations

import numpy as np

from perception import FaultParams, LidarTracker, TrackerParams
from sim.world import Box
from tests.perception.scenes import DT_S, hallway, run_scene


def _walker(t: float) -> np.ndarray:
    """One walker crossing the robot's view along the hallway at 1 m/s, 1 m to its left."""
    return np.array([[4.0 + 1.0 * t, 1.0]])


def test_a_walker_in_plain_view_is_tracked_with_one_stable_id() -> None:
    frames = run_scene(hallway(), _walker, 40)
    # Confirmed on the third scan (tick 2), then every tick the same one track.
    assert [len(f) for f in frames[:2]] == [0, 0]
    assert all(len(f) == 1 for f in frames[2:])
    assert {f[0].track_id for f in frames[2:]} == {1}
    last = frames[-1][0]
    assert np.hypot(*(last.position_W - _walker(39 * DT_S)[0])) < 0.15
    assert abs(float(last.velocity_W[0]) - 1.0) < 0.2 and abs(float(last.velocity_W[1])) < 0.2
    # The history spans the track's life at the planner's 0.1 s spacing, newest last.
    assert last.history_dt_s == 0.1
    assert len(last.history_W) == 33
    assert np.array_equal(last.history_W[-1], last.position_W)


def test_a_walker_occluded_for_a_second_keeps_its_id_when_it_reappears() -> None:
    # A pillar between the robot and the walker's line hides it for more than a second.
    def walker(t: float) -> np.ndarray:
        return np.array([[4.0 + 1.0 * t, 1.5]])

    pillar = Box(4.4, 0.9, 5.8, 1.1)
    frames = run_scene(hallway(pillar), walker, 50)
    ids = [tuple(t.track_id for t in f) for f in frames]
    hidden = [k for k, f in enumerate(ids) if not f and k > 2]
    assert hidden, "the walker must be out of sight for a while"
    assert (max(hidden) - min(hidden) + 1) * DT_S >= 0.8
    assert ids[-1] == (1,)
    assert {i for f in ids for i in f} == {1}


def test_a_track_whose_place_the_scan_shows_empty_dies_instead_of_coasting() -> None:
    def vanishing(t: float) -> np.ndarray:
        return _walker(t) if t < 2.0 else np.zeros((0, 2))

    frames = run_scene(hallway(), vanishing, 40)
    assert frames[19] and not frames[-1]
    # A walker gone in plain view is not coasted for max_coast_s: emitted no more than
    # emit_coast_s after the last hit.
    assert sum(1 for f in frames[20:] if f) <= 3


def test_a_false_positive_blob_never_becomes_a_confirmed_track() -> None:
    def blob(t: float) -> np.ndarray:
        # A body-sized blob for one scan at tick 5, and one for two scans at ticks 20-21.
        k = round(t / DT_S)
        if k == 5:
            return np.array([[7.0, -1.0]])
        if k in (20, 21):
            return np.array([[9.0, 1.0]])
        return np.zeros((0, 2))

    frames = run_scene(hallway(), blob, 40)
    assert all(not f for f in frames)


def test_random_false_detections_never_become_tracks() -> None:
    tracker = LidarTracker()
    rng = np.random.default_rng(3)
    emitted = 0
    for k in range(300):
        fakes = rng.uniform([0.0, -2.0], [20.0, 2.0], size=(int(rng.poisson(0.5)), 2))
        emitted += len(tracker.update(k * DT_S, fakes))
    assert emitted == 0
    assert tracker.confirmed_count == 0


def test_missed_detections_at_ten_percent_keep_the_track() -> None:
    faults = FaultParams(miss_rate=0.1, false_positives_per_scan=0.0, position_noise_m=0.0, latency_s=0.0)
    frames = run_scene(hallway(), _walker, 60, faults=faults, seed=1)
    assert all(len(f) == 1 for f in frames[5:])
    assert {f[0].track_id for f in frames[5:]} == {1}


def test_default_faults_keep_one_track_on_a_walker() -> None:
    frames = run_scene(hallway(), _walker, 60, faults=FaultParams(), seed=2)
    ids = {t.track_id for f in frames for t in f}
    assert ids == {1}
    assert sum(1 for f in frames[10:] if f) == 50


def test_latency_delays_the_tracks_by_one_scan_per_tick_of_latency() -> None:
    clean = run_scene(hallway(), _walker, 12)
    late = run_scene(hallway(), _walker, 12,
                     faults=FaultParams(miss_rate=0.0, false_positives_per_scan=0.0, position_noise_m=0.0, latency_s=0.1))
    assert [len(f) for f in clean] == [0, 0] + [1] * 10
    assert [len(f) for f in late] == [0, 0, 0] + [1] * 9
    # The late track is the one of a tick before, predicted forward a tick on its velocity.
    before = clean[-2][0]
    assert np.allclose(late[-1][0].position_W, before.position_W + 0.1 * before.velocity_W, atol=1e-9)
    assert np.allclose(late[-1][0].velocity_W, before.velocity_W, atol=1e-9)


def _oncoming(t: float) -> np.ndarray:
    """One person walking towards the robot at 1.65 m/s, 1 m to its left (the occluded-oncoming walker's speed)."""
    return np.array([[9.0 - 1.65 * t, 1.0]])


def test_a_late_track_is_emitted_where_the_walker_is_at_the_observation_time() -> None:
    for latency in (0.1, 0.2):
        faults = FaultParams(miss_rate=0.0, false_positives_per_scan=0.0, position_noise_m=0.0, latency_s=latency)
        frames = run_scene(hallway(), _oncoming, 30, faults=faults)
        for k in range(20, 30):  # the filter has settled on the walker's velocity
            (track,) = frames[k]
            error = float(np.hypot(*(track.position_W - _oncoming(k * DT_S)[0])))
            # Not where the detections put it, 1.65 m/s * latency = 0.165 / 0.33 m behind.
            assert error < 0.06, (latency, k, error)
            assert abs(float(track.velocity_W[0]) + 1.65) < 0.15
            # The history ends at the emitted position, still 0.1 s apart and moving with the walker.
            assert np.array_equal(track.history_W[-1], track.position_W)
            assert np.allclose(track.history_W[-1] - track.history_W[-2], 0.1 * track.velocity_W, atol=0.03)


def test_without_latency_the_tracks_are_as_of_the_scan_itself() -> None:
    tracker = LidarTracker()
    for k in range(5):
        tracker.update(k * DT_S, np.array([[4.0 + 0.1 * k, 1.0]]))
    (now,) = tracker.tracks()
    (same,) = tracker.tracks(at_time_s=0.4)
    (earlier,) = tracker.tracks(at_time_s=0.1)  # a time before the last update: as of the update
    (ahead,) = tracker.tracks(at_time_s=0.6)
    assert np.array_equal(same.position_W, now.position_W) and np.array_equal(same.history_W, now.history_W)
    assert np.array_equal(earlier.position_W, now.position_W)
    assert np.allclose(ahead.position_W, now.position_W + 0.2 * now.velocity_W, atol=1e-12)


def test_two_walkers_crossing_paths_keep_their_ids() -> None:
    def crossing(t: float) -> np.ndarray:
        return np.array([[4.0 + 1.0 * t, 1.2], [10.0 - 1.0 * t, -1.2]])

    frames = run_scene(hallway(), crossing, 60)
    by_id: dict[int, list[float]] = {}
    for f in frames:
        for tr in f:
            by_id.setdefault(tr.track_id, []).append(float(tr.position_W[1]))
    assert sorted(by_id) == [1, 2]
    # Each id stays on its own side of the hallway: no swap where they pass.
    assert all(max(ys) - min(ys) < 0.5 for ys in by_id.values())


def test_tracker_params_confirm_after_the_configured_hits() -> None:
    tracker = LidarTracker(TrackerParams(confirm_hits=5))
    counts = [len(tracker.update(k * DT_S, np.array([[3.0 + 0.1 * k, 0.0]]))) for k in range(7)]
    assert counts == [0, 0, 0, 0, 1, 1, 1]
