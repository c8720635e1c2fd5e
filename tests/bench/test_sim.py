"""``peekpass bench sim`` pieces run and report sane numbers (tiny counts; no timing targets here)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from bench import sim as bench
from experiments.errors import UsageError


def test_crowd_and_sensor_measurements_report_positive_rates() -> None:
    crowd, backend = bench._crowd(12, steps=20)
    assert crowd["humans"] == 12
    assert crowd["agent_steps_per_s"] > 0 and crowd["step_ms_median"] > 0
    sensors = bench._sensors(backend, updates=5)
    assert 0 < sensors["update_ms_median"] <= sensors["update_ms_p95"] + 1e-9


def test_pysocialforce_runs_on_the_same_humans_when_installed() -> None:
    pytest.importorskip("numba")
    _, backend = bench._crowd(6, steps=2)
    stats = bench._pysocialforce(backend, steps=3)
    if stats is None:
        pytest.skip("pysocialforce not installed")
    assert stats["humans"] == 6 and stats["agent_steps_per_s"] > 0


def test_zero_humans_is_a_usage_error() -> None:
    args = argparse.Namespace(humans=0, repeats=None, json=True)
    with pytest.raises(UsageError, match="--humans"):
        bench.run(args)


def test_the_scaling_curve_has_one_row_per_size_and_writes_its_csv_and_plot(tmp_path: Path) -> None:
    rows = bench.scaling(counts=(10, 30), steps=3, reference_max=10)
    assert [r["humans"] for r in rows] == [10, 30]
    assert rows[0]["numpy_step_ms"] is not None and rows[1]["numpy_step_ms"] is None  # above reference_max
    assert all(r["default_step_ms"] > 0 and r["grid_step_ms"] > 0 for r in rows)
    csv_path, png_path = bench.write_scaling(rows, tmp_path)
    assert len(csv_path.read_text().splitlines()) == 3 and png_path.stat().st_size > 0
