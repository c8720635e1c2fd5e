"""``peekpass bench sweep``: the R2 grid, its subsets and the engines, run tiny (counts only)."""

from __future__ import annotations

import argparse
import json

import pytest

from app.cli import build_parser
from bench.sweep import R2_PLANNERS, parse_engines, pick_episodes, planner_cpu, r2_grid, run
from experiments.errors import UsageError
from experiments.sweeps.figures import LENGTH_SCENARIOS, LENGTH_SPEEDS
from experiments.sweeps.runner import EpisodeOutcome, run_one


def test_the_r2_grid_is_900_episodes_of_four_planners_with_the_default_predictor() -> None:
    grid = r2_grid()
    assert len(grid) == 900 == len(LENGTH_SCENARIOS) * len(R2_PLANNERS) * len(LENGTH_SPEEDS) * 5
    assert {c.planner for c in grid} == {"peek", "cadrl", "psmm", "hateb"}
    assert {c.predictor for c in grid} == {None}  # CVM-S, the planners' default
    assert len({c.key for c in grid}) == 900
    assert len(r2_grid(quick=True)) == 8


def test_a_subset_is_fixed_drawn_from_the_grid_and_kept_in_grid_order() -> None:
    grid = r2_grid()
    subset = pick_episodes(grid, 40)
    assert len(subset) == 40 and len({c.key for c in subset}) == 40
    assert subset == pick_episodes(grid, 40)  # the same for every engine and run
    positions = [grid.index(c) for c in subset]
    assert positions == sorted(positions)
    assert {c.scenario for c in subset} == set(LENGTH_SCENARIOS)
    assert pick_episodes(grid, None) == grid and pick_episodes(grid, 5000) == grid
    with pytest.raises(UsageError):
        pick_episodes(grid, 0)


def test_engines_parse_and_unknown_ones_are_refused() -> None:
    assert parse_engines(None) == [("pool", 2), ("dask", 1), ("dask", 2)]
    assert parse_engines("pool:1, dask:3") == [("pool", 1), ("dask", 3)]
    for bad in ("ray:2", "pool", "dask:0", "pool:x"):
        with pytest.raises(UsageError):
            parse_engines(bad)


def test_the_cli_takes_the_sweep_options() -> None:
    args = build_parser().parse_args(["bench", "sweep", "--episodes", "40", "--engines", "dask:1,dask:2",
                                      "--json"])
    assert (args.target, args.episodes, args.engines, args.quick, args.max_time) == \
        ("sweep", 40, "dask:1,dask:2", False, None)


@pytest.mark.slow
def test_a_tiny_run_on_the_pool_and_a_dask_cluster_reports_every_episode(
        capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed")  # the `cluster` extra, which `make test` installs
    args = argparse.Namespace(quick=True, episodes=2, max_time=0.5, engines="pool:1,dask:1", json=True)
    assert run(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert (report["grid_episodes"], report["episodes"]) == (8, 2)
    assert [e["engine"] for e in report["engines"]] == ["pool:1", "dask:1"]
    assert [(e["episodes"], e["failed"], e["workers"]) for e in report["engines"]] == [(2, 0, 1), (2, 0, 1)]
    assert "targets_met" not in report  # a quick grid says nothing about the full one
    assert all(e["episode_cpu_s_mean"] > 0 for e in report["engines"])  # the workers' CPU came back


def test_an_outcome_carries_its_cpu_time_and_old_stored_outcomes_read_as_zero() -> None:
    config = r2_grid(quick=True)[0]
    outcome = EpisodeOutcome.from_json(run_one({**config.to_dict(), "max_time_s": 0.2}))
    assert outcome.ok and outcome.cpu_s > 0
    assert EpisodeOutcome.from_json(outcome.to_json()) == outcome
    stored = outcome.to_json()
    del stored["cpu_s"]
    assert EpisodeOutcome.from_json(stored).cpu_s == 0.0


def test_the_cpu_by_planner_splits_the_run_by_planner_and_its_shares_sum_to_one() -> None:
    grid = r2_grid()
    peek = next(c for c in grid if c.planner == "peek")
    hateb = next(c for c in grid if c.planner == "hateb")
    outcomes = [EpisodeOutcome(peek, {}, 2.0, cpu_s=1.0), EpisodeOutcome(hateb, {}, 5.0, cpu_s=4.0),
                EpisodeOutcome(peek, {}, 3.0, cpu_s=3.0)]
    split = planner_cpu(outcomes)
    assert list(split) == ["peek", "hateb"]
    assert split["peek"] == {"episodes": 2, "cpu_s_mean": 2.0, "cpu_share": 0.5}
    assert split["hateb"] == {"episodes": 1, "cpu_s_mean": 4.0, "cpu_share": 0.5}
    assert planner_cpu([]) == {}
