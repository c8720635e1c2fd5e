"""Sweep runner: config hashing, resume, failures, Dask, and the verdict rules."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from experiments.episode import TIMING_KEYS
from experiments.errors import UsageError
from experiments.sweeps import measures, summary
from experiments.sweeps.cli import _filter, cli_sweep, sweep
from experiments.sweeps.config import ConfigError, EpisodeConfig
from experiments.sweeps.figures import FIGURES, SweepOptions, exploration_weights
from experiments.sweeps.runner import EpisodeStore, run_sweep


def _cheap(seed: int, speed: float = 0.5) -> EpisodeConfig:
    """A real simulator episode that takes well under a second (follow planner, 2 s)."""
    return EpisodeConfig("hallway-25", "follow", seed, human_speed_mps=speed, max_time_s=2.0)


def test_key_is_stable_and_depends_on_every_field() -> None:
    base = EpisodeConfig.with_params("laned", "peek", 0, {"c3": 2.0, "c1": 1.0})
    same = EpisodeConfig.with_params("laned", "peek", 0, {"c1": 1.0, "c3": 2.0})
    assert base.key == same.key
    assert EpisodeConfig.from_dict(json.loads(json.dumps(base.to_dict()))) == base
    others = [
        EpisodeConfig.with_params("laned", "peek", 1, {"c1": 1.0, "c3": 2.0}),
        EpisodeConfig.with_params("laned", "peek", 0, {"c1": 1.0, "c3": 2.5}),
        EpisodeConfig.with_params("laned", "nopeek", 0, {"c1": 1.0, "c3": 2.0}),
        EpisodeConfig.with_params("laned", "peek", 0, {"c1": 1.0, "c3": 2.0}, max_time_s=5.0),
        EpisodeConfig.with_params("laned", "peek", 0, {"c1": 1.0, "c3": 2.0}, env="highway"),
    ]
    assert len({base.key, *(o.key for o in others)}) == len(others) + 1


@pytest.mark.parametrize(
    "kwargs, field",
    [({"human_speed_mps": -1.0}, "human_speed_mps"), ({"max_time_s": float("nan")}, "max_time_s"),
     ({"env": "carla"}, "env")],
)
def test_invalid_config_names_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        EpisodeConfig("hallway-25", "follow", 0, **kwargs)  # type: ignore[arg-type]


def test_exploration_weights_scale_the_ratio() -> None:
    for k in (0.01, 1.0, 100.0):
        for vary in ("both", "c1", "c3"):
            w = exploration_weights(k, 2.0, 30.0, vary)
            assert 1.0 / (w["c1"] * w["c3"]) == pytest.approx(k / (2.0 * 30.0))
    assert exploration_weights(100.0, 2.0, 30.0, "c1") == pytest.approx({"c1": 0.02, "c3": 30.0})
    assert exploration_weights(100.0, 2.0, 30.0, "c3") == pytest.approx({"c1": 2.0, "c3": 0.3})
    with pytest.raises(ValueError, match="vary"):
        exploration_weights(1.0, 2.0, 30.0, "c2")


def test_vary_is_for_the_laned_figure_only(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="laned"):
        sweep("speed", SweepOptions(quick=True, vary="c3"), tmp_path)


def test_sweep_stores_one_file_per_episode_and_resumes(tmp_path: Path) -> None:
    configs = [_cheap(0), _cheap(1)]
    first = run_sweep(configs, tmp_path, progress=False)
    assert (first.ran, first.reused, len(first.failed)) == (2, 0, 0)
    files = sorted((tmp_path / "episodes").glob("*.json"))
    assert [f.stem for f in files] == sorted(c.key for c in configs)
    stamps = {f: f.stat().st_mtime_ns for f in files}

    again = run_sweep(configs, tmp_path, progress=False)
    assert (again.ran, again.reused) == (0, 2)
    assert {f: f.stat().st_mtime_ns for f in files} == stamps
    assert [o.metrics for o in again.outcomes] == [o.metrics for o in first.outcomes]

    EpisodeStore(tmp_path / "episodes").path(configs[1]).unlink()
    third = run_sweep([*configs, _cheap(2)], tmp_path, progress=False)
    assert (third.ran, third.reused) == (2, 1)


def test_a_failing_episode_is_reported_not_stored(tmp_path: Path) -> None:
    bad = EpisodeConfig("no-such-hallway", "follow", 0)
    report = run_sweep([bad, _cheap(0)], tmp_path, progress=False)
    assert len(report.failed) == 1
    assert "no-such-hallway" in report.failed[0].error
    assert not EpisodeStore(tmp_path / "episodes").path(bad).exists()
    assert report.outcomes[1].ok and report.outcomes[1].metrics["elapsed_s"] > 0


@pytest.mark.slow
def test_local_processes_and_dask_cluster_give_the_same_metrics(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    configs = [_cheap(0), _cheap(1, speed=1.0)]
    local = run_sweep(configs, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(configs, tmp_path / "dask", cluster=cluster.scheduler_address, progress=False)
    assert remote.ran == 2 and not remote.failed
    drop = set(TIMING_KEYS)
    for a, b in zip(local.outcomes, remote.outcomes, strict=True):
        assert {k: v for k, v in a.metrics.items() if k not in drop} == {
            k: v for k, v in b.metrics.items() if k not in drop
        }
    assert len(list((tmp_path / "dask" / "episodes").glob("*.json"))) == 2


def test_missing_planners_are_named_and_skipped() -> None:
    configs = FIGURES["length"].build(SweepOptions(quick=True))
    kept, notes = _filter(configs, {"peek", "psmm"}, {"hallway-25"})
    assert {c.planner for c in kept} == {"peek", "psmm"}
    assert any("cadrl" in n and "hateb" in n for n in notes)


def test_bad_figure_and_env_are_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="valid figures"):
        sweep("nope", SweepOptions(), tmp_path)
    with pytest.raises(UsageError, match="runs only in"):
        sweep("length", SweepOptions(env="highway"), tmp_path)
    args = argparse.Namespace(figure="speed", quick=True, seeds=0, workers=1, cluster=None, out=str(tmp_path),
                              env="peekpass")
    with pytest.raises(UsageError, match="--seeds"):
        cli_sweep(args)


def test_full_length_grid_is_the_papers() -> None:
    configs = FIGURES["length"].build(SweepOptions())
    assert len(configs) == 3 * 15 * 6 * 5  # peek, blind, the three baselines and distilled
    assert max(c.human_speed_mps or 0.0 for c in configs) == 3.5
    assert FIGURES["social"].build(SweepOptions()) == configs


def _laned_rows(means: list[float]) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for i, m in enumerate(means):
        for s, jitter in enumerate((-0.05, 0.0, 0.05)):
            rows.append({"param_c1": 1.0, "param_c3": 10.0 ** -i, "avg_speed": m + jitter, "seed": s})
    return rows


def test_inverted_u_rule_can_fail() -> None:
    assert "**agrees**" in summary.laned(_laned_rows([0.8, 1.6, 1.0]))
    assert "**disagrees**" in summary.laned(_laned_rows([0.8, 1.0, 1.6]))
    assert "**disagrees**" in summary.laned(_laned_rows([1.0, 1.02, 1.0]))


def test_length_verdict_uses_paired_successful_runs() -> None:
    rows = []
    for seed in range(3):
        rows.append({"scenario": "hallway-100", "planner": "peek", "human_speed_mps": 0.5, "seed": seed,
                     "success": True, "time_to_goal_s": 40.0})
        rows.append({"scenario": "hallway-100", "planner": "psmm", "human_speed_mps": 0.5, "seed": seed,
                     "success": True, "time_to_goal_s": 60.0})
        rows.append({"scenario": "hallway-100", "planner": "hateb", "human_speed_mps": 0.5, "seed": seed,
                     "success": True, "time_to_goal_s": 30.0})
    text = summary.length(rows)
    assert "**disagrees**" in text and "clearly faster than 1 of 2" in text


def test_a_tiny_or_noisy_gain_is_not_a_clear_gain() -> None:
    assert measures.clear_gain([0.5, 0.6, 0.55], reference=1.5) is True
    assert measures.clear_gain([0.02, 0.01, 0.03], reference=1.3) is False  # below 5 %
    assert measures.clear_gain([0.9, -0.8, 0.3], reference=1.5) is False  # within the noise
    assert measures.clear_gain([0.5], reference=1.5) is None


def test_collided_episodes_do_not_count_as_speed() -> None:
    rows = _laned_rows([0.8, 1.6, 1.0])
    for row in rows:
        if row["param_c3"] == 1.0:  # the lowest ratio: every episode crashed, fast
            row.update(avg_speed=2.5, collisions_human=1)
    text = summary.laned(rows)
    assert "3/3" in text and "Every episode collided at 1/(c1 c3) = 1" in text
    assert "**not measured**" in text  # two collision-free ratios left: too few for a U


def test_crash_outcome_counts_as_collision_without_contact_counts() -> None:
    from experiments.sweeps.stats import collided

    crashed = {"outcome": "collision", "collisions_human": 0, "collisions_wall": 0}
    assert collided(crashed)
    assert not collided({**crashed, "outcome": "timeout"})
    rows = _laned_rows([0.8, 1.6, 1.0])
    for row in rows:
        if row["param_c3"] == 1.0:  # highway-env crash: outcome only, no contact counted
            row.update(avg_speed=2.5, outcome="collision", collisions_human=0)
    assert "Every episode collided at 1/(c1 c3) = 1" in summary.laned(rows)


def test_maneuver_timeline_keeps_time_order() -> None:
    from experiments.sweeps.runner import maneuver_timeline

    assert maneuver_timeline(["CRUISE", "CRUISE", "PEEK", "PASS", "PASS", "PASS"], 0.1) == "CRUISE:0.2 PEEK:0.1 PASS:0.3"
    assert maneuver_timeline([], 0.1) == ""


def test_oncoming_demo_rule_needs_a_peek_before_the_pass() -> None:
    good = {"scenario": "demo-oncoming", "seed": 0, "success": True, "collisions_human": 0,
            "personal_space_violations": 0, "maneuver_timeline": "CRUISE:2.0 PEEK:3.0 FOLLOW:4.0 PASS:5.0",
            "oncoming_gone_by_s": 8.5}
    blind = {**good, "seed": 1, "maneuver_timeline": "CRUISE:2.0 PASS:5.0 PEEK:1.0"}
    assert "1/1 episodes: **agrees**" in summary.demos([good])
    assert "1/2 episodes: **disagrees**" in summary.demos([good, blind])


def test_full_sweep_estimate_extrapolates_measured_cells_and_names_stand_ins() -> None:
    from experiments.sweeps.estimate import estimate

    rows = [{"scenario": s, "planner": p, "wall_s": w, "error": ""}
            for s in ("hallway-25", "hallway-50", "hallway-100")
            for p, w in (("peek", 4.0), ("psmm", 1.0), ("hateb", 3.0))]
    cells = estimate(rows)
    assert sum(c.episodes for c in cells) == 1350
    unmeasured = [c for c in cells if c.planner in ("cadrl", "blind", "distilled")]
    assert len(unmeasured) == 9 and all(c.stand_in and c.mean_wall_s == 2.0 for c in unmeasured)
    assert sum(c.total_s for c in cells) == pytest.approx(75 * 3 * (4.0 + 1.0 + 3.0 + 2.0 + 2.0 + 2.0))


def test_social_rule_lets_hateb_be_comparable_but_not_better() -> None:
    def rows(hateb: list[int], peek: list[int]) -> list[dict[str, object]]:
        out: list[dict[str, object]] = []
        for seed, (h, p, c) in enumerate(zip(hateb, peek, [4, 5, 4, 6], strict=True)):
            for planner, n in (("hateb", h), ("peek", p), ("cadrl", c)):
                out.append({"scenario": "hallway-50", "planner": planner, "human_speed_mps": 1.0, "seed": seed,
                            "human_path_changes": n, "personal_space_violations": 0})
        return out

    assert "Verdict (fewest path changes): **agrees**" in summary.social(rows([1, 0, 1, 1], [0, 1, 0, 1]))
    assert "Verdict (fewest path changes): **disagrees**" in summary.social(rows([0, 0, 0, 0], [2, 3, 2, 3]))


def test_r1_figure_shows_the_collision_rate_of_every_ratio() -> None:
    from experiments.sweeps.plots import laned_figure

    rows = _laned_rows([0.8, 1.6, 1.0])
    for row in rows:
        if row["param_c3"] == 1.0 and row["seed"] in (0, 1):  # two of three crashed at the lowest ratio
            row.update(outcome="collision", collisions_human=0)
    fig = laned_figure(rows, "R1")
    speed_ax, rate_ax = fig.axes
    xs, rates = rate_ax.lines[0].get_data()
    assert list(xs) == [1.0, 10.0, 100.0] and list(rates) == [pytest.approx(2 / 3), 0.0, 0.0]
    crosses = [c for c in speed_ax.collections if c.get_offsets().shape[0] and c.get_facecolor()[0][0] > 0.8]
    assert sum(c.get_offsets().shape[0] for c in crosses) == 2  # the crashed episodes are drawn, not dropped
    text = summary.laned(rows)
    assert "Collisions: 2 of 9 episodes" in text and "2/3" in text
