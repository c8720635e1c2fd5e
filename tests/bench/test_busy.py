"""``peekpass bench load --busy N``: the summary's counts, and one short run with a busy process beside it."""

from __future__ import annotations

import json
import multiprocessing
import time

import pytest

from app.cli import main
from bench.busy import Frame, spin, summarise


def _frames(tick_ms: list[float], held: list[bool], period_s: float = 0.05) -> list[Frame]:
    return [Frame(seq=i + 1, wall_s=100.0 + i * period_s, tick_ms=t, held=h)
            for i, (t, h) in enumerate(zip(tick_ms, held, strict=True))]


def test_misses_are_ticks_over_the_period_and_holds_are_counted_once_per_spell() -> None:
    frames = _frames([10.0, 60.0, 49.9, 51.0, 10.0, 10.0], [False, True, True, False, True, False])
    r = summarise(frames, ["fault: planner missed 3 deadlines in a row"], busy=1, duration_s=1.0, tick_hz=20.0)
    assert (r.ticks, r.frames, r.deadline_misses) == (6, 6, 2)
    assert r.holds == 2 and r.held_s == pytest.approx(0.15)
    assert r.passed == {"no_hold": False, "misses": False}
    assert r.tick_ms_max == 60.0


def test_a_gap_over_one_and_a_half_periods_is_a_late_tick_and_a_dropped_frame_is_not() -> None:
    frames = [Frame(1, 0.0, 5.0, False), Frame(2, 0.05, 5.0, False), Frame(3, 0.2, 5.0, False),
              Frame(5, 0.3, 5.0, False)]  # seq 4 never reached this client: two periods for two ticks
    r = summarise(frames, [], busy=2, duration_s=1.0, tick_hz=20.0)
    assert (r.ticks, r.late_ticks, r.holds) == (5, 1, 0)
    assert r.passed == {}  # the goals are stated at one busy process


def test_ticks_planned_with_a_smaller_soft_search_are_counted_with_the_deepest_level() -> None:
    frames = [Frame(1, 0.0, 5.0, False), Frame(2, 0.05, 60.0, False, degraded=1),
              Frame(3, 0.1, 40.0, False, degraded=2), Frame(4, 0.15, 10.0, False)]
    r = summarise(frames, [], busy=1, duration_s=1.0, tick_hz=20.0)
    assert (r.degraded_ticks, r.degraded_max_level) == (2, 2)
    assert summarise(frames[:1], [], busy=1, duration_s=1.0, tick_hz=20.0).degraded_ticks == 0


def test_a_spin_process_ends_on_its_deadline() -> None:
    p = multiprocessing.get_context("spawn").Process(target=spin, args=(time.monotonic() + 0.5,))
    p.start()
    p.join(timeout=60.0)
    assert p.exitcode == 0


@pytest.mark.slow
def test_a_short_busy_run_reads_the_loop_and_stops_every_process(capsys: pytest.CaptureFixture[str]) -> None:
    before = {c.pid for c in multiprocessing.active_children()}
    code = main(["bench", "load", "--busy", "1", "--duration", "4", "--json"])
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code in (0, 1)  # the goals are wall-clock figures: the benchmark's verdict, not this test's
    assert report["busy"] == 1 and report["error"] == ""
    assert report["frames"] > 0 and report["ticks"] >= report["frames"]
    assert 0 <= report["deadline_misses"] <= report["frames"]
    assert set(report["passed"]) == {"no_hold", "misses"}
    assert 0 <= report["degraded_ticks"] <= report["frames"] and 0 <= report["degraded_max_level"] <= 3
    assert {c.pid for c in multiprocessing.active_children()} <= before
