"""The figures of ``peekpass bench load --recording compare``: tick and period statistics, recorded size."""

from __future__ import annotations

import math
from pathlib import Path

from bench.load import _tick_figures
from bench.load_recording import recorded_rate
from experiments.episode import run_episode
from recording.episode import EpisodeRecorder


def test_period_jitter_uses_consecutive_ticks_only() -> None:
    # seq 1, 2, 3 every 100 ms, then seq 5 (4 was not received): that gap is no period
    ticks = [(1, 10.0, 5.0), (2, 10.1, 6.0), (3, 10.2, 7.0), (5, 10.9, 8.0), (6, 11.1, 9.0)]
    fig = _tick_figures(ticks)
    assert math.isclose(fig["tick_ms_p50"], 7.0)
    periods = [100.0, 100.0, 200.0]
    mean = sum(periods) / 3
    assert math.isclose(fig["period_jitter_ms"], math.sqrt(sum((p - mean) ** 2 for p in periods) / 3), rel_tol=1e-6)
    assert _tick_figures(None) == {}


def test_recorded_rate_reads_bytes_and_recorded_time_from_the_files(tmp_path: Path) -> None:
    hook = EpisodeRecorder(tmp_path / "a.mcap")
    try:
        run_episode("hallway-25", "blind", seed=0, max_time_s=1.0, on_tick=hook)
    finally:
        hook.close()
    rate = recorded_rate(tmp_path)
    assert rate["ticks"] == 10 and rate["truncated_files"] == 0
    assert rate["bytes"] == (tmp_path / "a.mcap").stat().st_size
    assert math.isclose(rate["recorded_s"], 0.9, abs_tol=1e-6)  # 10 ticks, 0.1 s of sim time apart
    assert math.isclose(rate["mb_per_min"], rate["bytes"] / 1e6 / (0.9 / 60), rel_tol=1e-6)
