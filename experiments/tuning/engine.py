"""Run a tuning job on the sweep machinery, resumably, and read its Pareto points.

``TuningEngine.run`` turns a stored job's spec into episodes
(``experiments.tuning.grid``), skips those the job already has, takes those
another job already ran (same content hash) from the store, and runs the rest
through ``experiments.sweeps.runner.iter_outcomes``: by default in one local
worker process at low priority (``nice``), so a live control loop on the same
machine keeps its tick time; on a Dask cluster when an address is given (the
same one ``peekpass sweep --cluster`` takes). Each outcome is committed as it
arrives, so a job stopped at any point resumes where it was.

Reference: A. Sharma and J. P. How, "Look Before You Leap" (the risk
parameters alpha_peek, eps_peek and the weights c1, c3 being tuned).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import iter_outcomes
from experiments.tuning.grid import time_limit_s
from experiments.tuning.pareto import Episode, Measure, Point, build_points, choose_measures
from experiments.tuning.store import JobRecord, TuningStore

#: niceness of local tuning workers (19 is the lowest priority)
DEFAULT_NICE = 10


class StopSignal:
    """Asks a running job to stop, saying which status it ends in (``cancelled`` or ``interrupted``)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.status = "cancelled"

    def request(self, status: str = "cancelled") -> None:
        self.status = status
        self.event.set()

    @property
    def requested(self) -> bool:
        return self.event.is_set()


@dataclass(frozen=True)
class Progress:
    """How far a job is.

    Attributes:
        total: episodes in the job.
        done: episodes finished (run or reused).
        failed: episodes whose run raised.
        ran: episodes run in this session (the ETA's sample).
        elapsed_s: wall time of this session [s].
    """

    total: int
    done: int
    failed: int
    ran: int
    elapsed_s: float

    @property
    def fraction(self) -> float:
        return 1.0 if self.total == 0 else min(1.0, (self.done + self.failed) / self.total)

    @property
    def eta_s(self) -> float | None:
        """Seconds left at this session's pace; None before the first episode of the session."""
        if self.ran == 0:
            return None if self.fraction < 1.0 else 0.0
        return max(0, self.total - self.done - self.failed) * self.elapsed_s / self.ran


ProgressCallback = Callable[[Progress], None]


class TuningEngine:
    """Runs stored jobs.

    Args:
        store: where jobs and episodes live.
        workers: local worker processes.
        cluster: Dask scheduler address, or None to run locally.
        nice: niceness of local workers (0: run in this process, as ``peekpass sweep`` does).
    """

    def __init__(self, store: TuningStore, *, workers: int = 1, cluster: str | None = None,
                 nice: int = DEFAULT_NICE) -> None:
        self.store = store
        self.workers = workers
        self.cluster = cluster
        self.nice = nice

    def run(self, job_id: str, *, stop: StopSignal | None = None,
            on_progress: ProgressCallback | None = None) -> JobRecord:
        """Run what the job still lacks; returns the job with its final status.

        Raises:
            KeyError: no such job.
        """
        job = self.store.get_job(job_id)
        if job is None:
            raise KeyError(job_id)
        start = time.monotonic()
        todo = self._todo(job)
        ran = 0

        def report() -> None:
            if on_progress is None:
                return
            now = self.store.get_job(job_id)
            assert now is not None
            on_progress(Progress(now.total, now.done, now.failed, ran, time.monotonic() - start))

        report()
        try:
            settings = {config.key: setting for setting, config in todo}
            configs = [config for _, config in todo]
            for outcome in iter_outcomes(configs, workers=self.workers, cluster=self.cluster, nice=self.nice,
                                         stop=None if stop is None else stop.event):
                self.store.add_episode(job_id, settings[outcome.config.key], outcome)
                ran += 1
                report()
        except Exception as exc:  # noqa: BLE001 - a job that cannot run is marked, never left running
            self.store.finish_job(job_id, "failed", f"{type(exc).__name__}: {exc}")
        else:
            if stop is not None and stop.requested:
                self.store.finish_job(job_id, stop.status, "" if stop.status == "cancelled" else "server stopped")
            else:
                self.store.finish_job(job_id, "succeeded")
        final = self.store.get_job(job_id)
        assert final is not None
        return final

    def _todo(self, job: JobRecord) -> list[tuple[dict[str, float], EpisodeConfig]]:
        """Episodes still to run; those another job finished are copied in first."""
        have = {outcome.config.key for _, outcome in self.store.episodes(job.job_id)}
        self.store.reset_failed(job.job_id)
        todo = []
        for setting, config in job.spec.configs():
            if config.key in have:
                continue
            have.add(config.key)
            cached = self.store.find_episode(config)
            if cached is not None:
                self.store.add_episode(job.job_id, setting, cached)
            else:
                todo.append((setting, config))
        return todo


def job_episodes(store: TuningStore, job: JobRecord) -> list[Episode]:
    """The job's finished episodes, as the front needs them."""
    return [
        Episode(setting=setting, seed=o.config.seed, human_speed_mps=o.config.human_speed_mps, metrics=o.metrics,
                max_time_s=time_limit_s(o.config), key=o.config.key)
        for setting, o in store.episodes(job.job_id)
    ]


def job_plot(store: TuningStore, job: JobRecord, progress: str | None = None,
             safety: str | None = None) -> tuple[Measure, Measure, list[Point]]:
    """The job's plot so far: its two measures (those asked for, or the first of the defaults that
    tell the job's settings apart: ``pareto.choose_measures``) and its points, the front marked.

    Raises:
        experiments.tuning.pareto.MeasureError: an unknown measure name.
    """
    episodes = job_episodes(store, job)
    x, y = choose_measures(episodes, progress, safety)
    return x, y, build_points(episodes, x, y)


def job_points(store: TuningStore, job: JobRecord, progress: str = "time_to_goal_s",
               safety: str = "late_detections") -> list[Point]:
    """The job's points so far (one per setting with a finished episode), the front marked.

    Raises:
        experiments.tuning.pareto.MeasureError: an unknown measure name.
    """
    return job_plot(store, job, progress, safety)[2]
