"""The Pareto front of a tuning job: dominance, ties, directions, failures, no NaN."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from experiments.tuning.pareto import (
    PROGRESS,
    SAFETY,
    Episode,
    MeasureError,
    build_points,
    dominates,
    front_mask,
    progress_value,
    safety_measure,
    safety_values,
)

TIME = PROGRESS["time_to_goal_s"]
SPEED = PROGRESS["avg_speed"]
LATE = SAFETY["late_detections"]
GAP = SAFETY["min_distance_m"]


def _ep(a: float, seed: int = 0, *, ok: bool = True, **metrics: float | None) -> Episode:
    base: dict[str, object] = {"success": ok, "time_to_goal_s": 10.0 if ok else None, "avg_speed": 2.0,
                               "path_length_m": 20.0, "late_detections": 0, "min_distance_m": 1.0,
                               "collisions_human": 0, "collisions_wall": 0}
    base.update(metrics)
    return Episode(setting={"alpha_peek": a}, seed=seed, human_speed_mps=None, metrics=base, max_time_s=60.0,
                   key=f"k{a}-{seed}")


def test_a_point_better_in_one_measure_and_equal_in_the_other_dominates() -> None:
    assert dominates((5.0, 1.0), (6.0, 1.0), (TIME, LATE))
    assert not dominates((6.0, 1.0), (5.0, 1.0), (TIME, LATE))


def test_equal_points_do_not_dominate_each_other_and_are_both_on_the_front() -> None:
    assert not dominates((5.0, 1.0), (5.0, 1.0), (TIME, LATE))
    assert front_mask([(5.0, 1.0), (5.0, 1.0), (6.0, 2.0)], (TIME, LATE)) == [True, True, False]


def test_a_trade_off_keeps_both_ends_on_the_front() -> None:
    # fast but risky, slow but safe, and one worse than the fast one in both
    assert front_mask([(5.0, 3.0), (9.0, 0.0), (6.0, 4.0)], (TIME, LATE)) == [True, True, False]


def test_directions_per_measure_more_distance_and_more_speed_are_better() -> None:
    # (speed, gap): the first is faster and keeps more distance
    assert dominates((2.5, 1.0), (2.0, 0.5), (SPEED, GAP))
    assert not dominates((2.0, 0.5), (2.5, 1.0), (SPEED, GAP))
    assert front_mask([(2.0, 0.5), (2.5, 1.0)], (SPEED, GAP)) == [False, True]


def test_a_failed_episode_counts_at_the_time_limit_and_its_speed_over_the_limit() -> None:
    crash = _ep(0.1, ok=False, time_to_goal_s=None, avg_speed=3.0, path_length_m=12.0)
    assert progress_value(TIME, crash) == 60.0
    assert progress_value(SPEED, crash) == pytest.approx(12.0 / 60.0)


def test_a_failed_episode_counts_as_the_least_safe_value_the_job_saw() -> None:
    eps = [_ep(0.1, late_detections=0), _ep(0.2, late_detections=4), _ep(0.3, ok=False, late_detections=1)]
    assert safety_values(LATE, eps) == [0.0, 4.0, 4.0]
    gaps = [_ep(0.1, min_distance_m=1.5), _ep(0.2, min_distance_m=0.3), _ep(0.3, ok=False, min_distance_m=0.9)]
    assert safety_values(GAP, gaps) == [1.5, 0.3, 0.3]


def test_fast_settings_that_crash_are_not_on_the_front() -> None:
    eps = [
        _ep(0.1, 0, time_to_goal_s=12.0, late_detections=1), _ep(0.1, 1, time_to_goal_s=12.0, late_detections=1),
        # fastest when it arrives, but one of its two seeds crashed
        _ep(0.5, 0, time_to_goal_s=6.0, late_detections=2), _ep(0.5, 1, ok=False, late_detections=0),
    ]
    points = build_points(eps, TIME, LATE)
    assert [p.setting for p in points] == [{"alpha_peek": 0.1}, {"alpha_peek": 0.5}]
    assert [p.on_front for p in points] == [True, False]
    assert points[1].progress.mean == pytest.approx((6.0 + 60.0) / 2)
    assert points[1].safety.mean == pytest.approx(2.0)  # the crash counts the worst the job saw
    assert points[1].failures == 1 and points[1].episodes == 2


def test_collisions_add_human_and_wall_contacts() -> None:
    assert safety_values(SAFETY["collisions"], [_ep(0.1, collisions_human=1, collisions_wall=2)]) == [3.0]


def test_missing_distance_counts_as_the_best_the_job_saw_never_nan() -> None:
    eps = [_ep(0.1, min_distance_m=None), _ep(0.2, min_distance_m=0.7), _ep(0.3, min_distance_m=math.inf)]
    assert safety_values(GAP, eps) == [0.7, 0.7, 0.7]
    assert safety_values(GAP, [_ep(0.1, min_distance_m=None)]) == [0.0]


def test_points_carry_the_seed_spread_and_episode_keys_in_seed_order() -> None:
    eps = [_ep(0.1, 1, time_to_goal_s=14.0), _ep(0.1, 0, time_to_goal_s=10.0)]
    (point,) = build_points(eps, TIME, LATE)
    assert (point.progress.mean, point.progress.lo, point.progress.hi) == (12.0, 10.0, 14.0)
    assert point.progress.std == pytest.approx(2.0)
    assert point.keys == ("k0.1-0", "k0.1-1")


def test_unknown_measure_names_the_valid_ones() -> None:
    with pytest.raises(MeasureError, match="late_detections"):
        safety_measure("speediness")


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=30))
def test_the_front_is_never_empty_and_no_front_point_is_dominated(values: list[tuple[float, float]]) -> None:
    mask = front_mask(values, (TIME, GAP))
    assert any(mask)
    for on, mine in zip(mask, values, strict=True):
        dominated = any(dominates(other, mine, (TIME, GAP)) for other in values)
        assert on is (not dominated)


metric = st.one_of(st.none(), st.floats(min_value=0.0, max_value=1e6), st.sampled_from([math.nan, math.inf, -math.inf]))


@given(st.lists(st.tuples(st.booleans(), metric, metric), min_size=1, max_size=20))
def test_points_are_nan_free_whatever_the_metrics(rows: list[tuple[bool, float | None, float | None]]) -> None:
    eps = [_ep(0.1 * (i % 3), i, ok=ok, time_to_goal_s=t, min_distance_m=g) for i, (ok, t, g) in enumerate(rows)]
    for point in build_points(eps, TIME, GAP):
        for spread in (point.progress, point.safety):
            assert all(math.isfinite(v) for v in (spread.mean, spread.lo, spread.hi, spread.std))
