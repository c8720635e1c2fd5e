"""``peekpass bench sim`` pieces run and report sane numbers (tiny counts; no timing targets here)."""

from __future__ import annotations

import argparse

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
