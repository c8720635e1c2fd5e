"""``peekpass bench TARGET`` routes every target to a module of the top-level ``bench`` package."""

from __future__ import annotations

import importlib
from pathlib import Path
from types import SimpleNamespace

import pytest

import bench
from app.cli import build_parser
from bench import dispatch
from bench.dispatch import BENCHMARKS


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


def test_every_benchmark_lives_in_the_top_level_bench_package() -> None:
    assert {m.split(".")[0] for m in BENCHMARKS.values()} == {"bench"}
    assert not (Path(bench.__file__).parents[1] / "app" / "bench").exists()


@pytest.mark.parametrize(("argv", "module"), [
    (["bench", "load"], "bench.load"),
    (["bench", "load", "--recording", "on"], "bench.load"),
    (["bench", "load", "--recording", "compare"], "bench.load_recording"),
    (["bench", "load", "--busy", "2"], "bench.busy"),
    (["bench", "stream"], "bench.stream"),
])
def test_the_load_options_that_pick_another_benchmark_are_routed_to_it(
        argv: list[str], module: str, monkeypatch: pytest.MonkeyPatch) -> None:
    ran: list[str] = []

    def fake_import(name: str) -> SimpleNamespace:
        def run(args: object) -> int:
            ran.append(name)
            return 0

        return SimpleNamespace(run=run)

    monkeypatch.setattr(dispatch.importlib, "import_module", fake_import)
    assert dispatch.cli_bench(build_parser().parse_args(argv)) == 0
    assert ran == [module]
