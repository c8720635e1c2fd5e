"""Tuning jobs: run, store, reuse, cancel, resume, interrupted by a restart."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from experiments.episode import TIMING_KEYS
from experiments.sweeps import runner
from experiments.tuning.engine import Progress, StopSignal, TuningEngine, job_points
from experiments.tuning.grid import TuningSpec
from experiments.tuning.store import JobRecord, TuningStore

#: short episodes: overtake reaches its goal in about 8 s of simulated time
MAX_TIME_S = 12.0


def _spec(n_alpha: int = 2, seeds: tuple[int, ...] = (0,)) -> TuningSpec:
    return TuningSpec(scenario="overtake", ranges=({"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": n_alpha},),
                      seeds=seeds, max_time_s=MAX_TIME_S)  # type: ignore[arg-type]


def test_a_job_runs_every_episode_stores_it_and_gives_one_point_per_setting(tmp_path: Path) -> None:
    store = TuningStore(tmp_path / "t.sqlite3", owner="me")
    job = store.create_job(_spec(seeds=(0, 1)))
    seen: list[Progress] = []
    final = TuningEngine(store, nice=0).run(job.job_id, on_progress=seen.append)
    assert (final.status, final.total, final.done, final.failed) == ("succeeded", 4, 4, 0)
    assert [p.done for p in seen] == [0, 1, 2, 3, 4]
    assert seen[-1].fraction == 1.0 and seen[-1].eta_s == 0.0
    points = job_points(store, final, "time_to_goal_s", "min_distance_m")
    assert [p.setting for p in points] == [{"alpha_peek": 0.1}, {"alpha_peek": 0.5}]
    assert [p.episodes for p in points] == [2, 2]
    assert any(p.on_front for p in points)
    # a fresh store on the same file (a restart) reads the same job back
    again = TuningStore(tmp_path / "t.sqlite3", owner="other")
    assert again.get_job(job.job_id) == final
    assert len(again.episodes(job.job_id)) == 4


def test_seeds_0_and_1_of_a_job_are_different_episodes(tmp_path: Path) -> None:
    # overtake has no random crowd: the seed reaches the episode through the planner's samples
    store = TuningStore(tmp_path / "t.sqlite3")
    job = store.create_job(TuningSpec(scenario="overtake", ranges=({"name": "alpha_peek", "lo": 0.2, "hi": 0.2,
                                                                    "n": 1},), seeds=(0, 1)))  # type: ignore[arg-type]
    TuningEngine(store, nice=0).run(job.job_id)
    by_seed = {o.config.seed: o.metrics for _, o in store.episodes(job.job_id)}
    assert sorted(by_seed) == [0, 1]
    drop = {"seed", *TIMING_KEYS}
    a, b = ({k: v for k, v in m.items() if k not in drop} for m in (by_seed[0], by_seed[1]))
    assert a != b and a["min_distance_m"] != b["min_distance_m"]
    (point,) = job_points(store, store.get_job(job.job_id), "time_to_goal_s", "min_distance_m")  # type: ignore[arg-type]
    assert point.safety.lo < point.safety.hi  # the seed spread bar is not a dot


def test_a_second_job_reuses_the_episodes_another_job_ran(tmp_path: Path) -> None:
    store = TuningStore(tmp_path / "t.sqlite3")
    engine = TuningEngine(store, nice=0)
    engine.run(store.create_job(_spec(n_alpha=2)).job_id)
    runs: list[Progress] = []
    second = engine.run(store.create_job(_spec(n_alpha=3)).job_id, on_progress=runs.append)
    # alpha 0.1 and 0.5 are shared; only 0.3 runs
    assert (second.done, runs[-1].ran) == (3, 1)


def test_a_failed_run_is_counted_not_stored(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = runner._run_peekpass

    def flaky(config: Any) -> dict[str, Any]:
        if config.params["alpha_peek"] == 0.5:
            raise RuntimeError("boom")
        return real(config)

    monkeypatch.setattr(runner, "_run_peekpass", flaky)
    store = TuningStore(tmp_path / "t.sqlite3")
    final = TuningEngine(store, nice=0).run(store.create_job(_spec()).job_id)
    assert (final.status, final.done, final.failed) == ("succeeded", 1, 1)
    assert [s for s, _ in store.episodes(final.job_id)] == [{"alpha_peek": 0.1}]


@pytest.mark.slow
def test_a_cancelled_job_stops_in_the_low_priority_worker_and_resumes_with_what_is_missing(tmp_path: Path) -> None:
    store = TuningStore(tmp_path / "t.sqlite3")
    engine = TuningEngine(store, nice=5)
    job = store.create_job(_spec(n_alpha=4))
    stop = StopSignal()

    def stop_after_first(p: Progress) -> None:
        if p.done >= 1:
            stop.request("cancelled")

    cancelled = engine.run(job.job_id, stop=stop, on_progress=stop_after_first)
    assert cancelled.status == "cancelled"
    assert 1 <= cancelled.done < 4
    resumed = store.resume_job(job.job_id)
    assert resumed is not None and resumed.status == "running"
    runs: list[Progress] = []
    final = TuningEngine(store, nice=0).run(job.job_id, on_progress=runs.append)
    assert (final.status, final.done) == ("succeeded", 4)
    assert runs[-1].ran == 4 - cancelled.done


def _worker_pids() -> list[int]:
    """This process's episode worker processes (from /proc)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rpartition(")")[2].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and b"spawn_main" in cmdline:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.slow
def test_a_worker_killed_mid_job_fails_the_job_instead_of_hanging_and_it_resumes(tmp_path: Path) -> None:
    store = TuningStore(tmp_path / "t.sqlite3")
    job = store.create_job(_spec(n_alpha=4))
    killed: list[int] = []

    def kill_worker(p: Progress) -> None:
        if p.done >= 1 and not killed:
            killed.extend(_worker_pids())
            for pid in killed:
                os.kill(pid, signal.SIGKILL)

    ended: list[JobRecord] = []
    runner_thread = threading.Thread(
        target=lambda: ended.append(TuningEngine(store, nice=5).run(job.job_id, on_progress=kill_worker)), daemon=True)
    runner_thread.start()
    runner_thread.join(120.0)  # a bound against the hang this guards against, not a speed check
    assert ended, "the job still waits for the killed worker"
    broken = ended[0]
    assert killed
    assert broken.status == "failed"
    assert broken.error.startswith("WorkerDied"), broken.error
    assert 1 <= broken.done < 4
    store.resume_job(job.job_id)
    assert TuningEngine(store, nice=5).run(job.job_id).done == 4


def test_a_job_left_running_by_a_dead_process_is_marked_interrupted(tmp_path: Path) -> None:
    old = TuningStore(tmp_path / "t.sqlite3", owner="host:1:old")
    job = old.create_job(_spec())
    mine = old.create_job(_spec())
    new = TuningStore(tmp_path / "t.sqlite3", owner="host:1:old")
    assert new.interrupt_orphans(lambda owner: False) == []  # its own jobs are not orphans
    restarted = TuningStore(tmp_path / "t.sqlite3", owner="host:2:new")
    assert sorted(restarted.interrupt_orphans(lambda owner: False)) == sorted([job.job_id, mine.job_id])
    record = restarted.get_job(job.job_id)
    assert record is not None and record.status == "interrupted" and "stopped" in record.error
    assert restarted.interrupt_orphans(lambda owner: True) == []


def test_final_statuses_are_checked(tmp_path: Path) -> None:
    store = TuningStore(tmp_path / "t.sqlite3")
    with pytest.raises(ValueError, match="final status"):
        store.finish_job("x", "running")


@pytest.mark.slow
def test_a_job_runs_on_a_dask_cluster_stops_there_and_resumes(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    store = TuningStore(tmp_path / "t.sqlite3")
    job = store.create_job(_spec(n_alpha=3))
    stop = StopSignal()

    def stop_after_first(p: Progress) -> None:
        if p.done >= 1:
            stop.request("cancelled")

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        engine = TuningEngine(store, cluster=cluster.scheduler_address)
        cancelled = engine.run(job.job_id, stop=stop, on_progress=stop_after_first)
        assert cancelled.status == "cancelled" and 1 <= cancelled.done < 3
        store.resume_job(job.job_id)
        final = engine.run(job.job_id)
    assert (final.status, final.done) == ("succeeded", 3)
