"""``peekpass bench TARGET`` routes every target, and only the web app's own benchmarks live in ``app``."""

from __future__ import annotations

import importlib

import pytest

from app.bench.dispatch import BENCHMARKS
from app.cli import build_parser

#: benchmarks of the web app itself, or of the drive under the app's safety governor
APP_TARGETS = {"stream", "load", "can", "tuning"}


def test_every_target_of_the_cli_contract_parses_and_has_a_module_with_run() -> None:
    # DESIGN.md section 6 names planner|sim|predictor|stream; load, can, tuning, sweep, tracker and
    # crowd-models (issue 32) came later
    assert set(BENCHMARKS) == {"planner", "sim", "crowd-models", "predictor", "sweep", "tracker", "stream", "load",
                               "can", "tuning"}
    for target, module_name in BENCHMARKS.items():
        assert build_parser().parse_args(["bench", target]).target == target
        assert callable(importlib.import_module(module_name).run), target


def test_an_unknown_target_is_refused_by_the_parser() -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "nope"])


def test_headless_benchmarks_live_in_the_top_level_bench_package() -> None:
    outside = {t for t, m in BENCHMARKS.items() if m.startswith("bench.")}
    inside = {t for t, m in BENCHMARKS.items() if m.startswith("app.bench.")}
    assert outside == {"planner", "sim", "crowd-models", "predictor", "sweep", "tracker"}
    assert inside == APP_TARGETS
