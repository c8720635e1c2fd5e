"""Tuning jobs: ``POST /api/tuning``, ``GET /api/tuning[/{id}]``, ``DELETE /api/tuning/{id}``, resume.

A job sweeps risk parameters of the peek-and-pass planner of Sharma & How
("Look Before You Leap") and answers with the speed-safety Pareto front
(``app.web.tuning``, ``experiments.tuning``). Parameters not varied take their
live values at the job's start; the scenario defaults to the running one.
Ranges are checked by the planner's own parameter model: a bad one is a 422
naming the field. One job at a time: a second is a 409 naming the running
job's id. ``GET /api/tuning/{id}?progress=..&safety=..`` picks the plot's
measures; "apply" in the dashboard is a plain ``PATCH /api/params``.
``POST /api/tuning/{id}/recording`` opens one episode of a point: it is run
again, deterministically, with the recorder on (``app.web.tuning_recordings``),
and the answer names the replay page that shows it.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from starlette.requests import HTTPConnection

from app.web.ids import JobId
from app.web.routes.deps import RuntimeDep
from app.web.tuning import JobRunning, NotResumable, TuningManager
from app.web.tuning_recordings import RecordBusy, RecordFailed, RecordTimeout
from experiments.sweeps.runner import EpisodeOutcome
from experiments.tuning.engine import job_plot
from experiments.tuning.grid import (
    DEFAULT_RANGES,
    DEFAULT_SEEDS,
    MAX_TUNING_SEED,
    ParamRange,
    TuningSpec,
    default_params,
    overrides_from,
)
from experiments.tuning.pareto import DEFAULT_PROGRESS, DEFAULT_SAFETY, PROGRESS, SAFETY, Point
from experiments.tuning.store import JobRecord
from planner.registry import PLANNERS

router = APIRouter(prefix="/api/tuning", tags=["tuning"])


class TuningIn(BaseModel):
    """A job to start: what to vary and over which episodes (other parameters: the live values)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    scenario: str | None = Field(default=None, max_length=64, description="scenario (default: the running one)")
    planner: str | None = Field(default=None, max_length=64,
                                description="planner (default: the live one, or peek if it has no parameters)")
    ranges: list[ParamRange] = Field(min_length=1, max_length=4, examples=[[
        {"name": "alpha_peek", "lo": 0.05, "hi": 0.5, "n": 6}, {"name": "eps_peek", "lo": 0.0, "hi": 0.1, "n": 5}]])
    seeds: list[int] = Field(min_length=1, max_length=200, description=f"episode seeds, each below {MAX_TUNING_SEED}")
    human_speeds_mps: list[float] = Field(default_factory=list, max_length=20,
                                          description="walker speeds [m/s] (empty: the scenario's)")
    max_time_s: float | None = Field(default=None, gt=0.0, le=3600.0, description="episode time limit [s]")


class SpreadOut(BaseModel):
    mean: float
    lo: float
    hi: float
    std: float


class EpisodeRefOut(BaseModel):
    """One finished episode of a point (what ``POST /api/tuning/{id}/recording`` takes)."""

    key: str
    seed: int
    human_speed_mps: float | None
    outcome: str


class PointOut(BaseModel):
    """One parameter setting: its two measures over its episodes, and whether it is on the front."""

    setting: dict[str, float]
    on_front: bool
    episodes: int
    failures: int
    keys: list[str]
    runs: list[EpisodeRefOut] = Field(description="its episodes, in the order of keys")
    progress: SpreadOut
    safety: SpreadOut


class EpisodeIn(BaseModel):
    """One episode of a job's point: the point's setting, the episode's seed and walker speed."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    setting: dict[str, float] = Field(max_length=8, description="the point's setting, as in the job's points")
    seed: int = Field(ge=0, lt=MAX_TUNING_SEED)
    human_speed_mps: float | None = Field(default=None, ge=0.0, le=10.0,
                                          description="the episode's walker speed [m/s] (null: the scenario's)")


class EpisodeRecordingOut(BaseModel):
    """Where the dashboard opens an episode's recording."""

    id: str = Field(description="recording id (GET /api/replay/{id})")
    replay_url: str
    key: str
    ticks: int = Field(description="control ticks of the recording (the re-run's; a reused file's own count)")
    outcome: str = Field(description="the re-run's outcome")
    stored_outcome: str = Field(description="the job's stored outcome of the episode")
    note: str = Field(description="empty when the re-run reproduced the stored ticks and outcome")
    reused: bool = Field(description="the recording existed already (nothing ran)")


class MeasureOut(BaseModel):
    name: str
    label: str
    direction: str


class JobOut(BaseModel):
    """A tuning job: spec, status, progress with ETA, and its points so far."""

    id: str
    status: str
    spec: dict[str, Any]
    total: int
    done: int
    failed: int
    fraction: float
    eta_s: float | None
    created_s: float
    started_s: float | None
    finished_s: float | None
    error: str
    progress_measure: MeasureOut
    safety_measure: MeasureOut
    live: dict[str, float]
    points: list[PointOut]


class JobSummaryOut(BaseModel):
    id: str
    status: str
    scenario: str
    total: int
    done: int
    created_s: float


class DefaultsOut(BaseModel):
    """The workbench's starting job; a job's plot measures, when none is asked for, are the first of
    these lists that tell its settings apart (two distinct values or more)."""

    ranges: list[ParamRange]
    seeds: list[int]
    progress_measures: list[str]
    safety_measures: list[str]


class JobsOut(BaseModel):
    running: str | None
    jobs: list[JobSummaryOut]
    progress_measures: list[MeasureOut]
    safety_measures: list[MeasureOut]
    defaults: DefaultsOut


def get_tuning(conn: HTTPConnection) -> TuningManager:
    manager: TuningManager | None = getattr(conn.app.state, "tuning", None)
    if manager is None:
        raise HTTPException(status_code=503, detail="tuning needs the run history (PEEKPASS_STORE)")
    return manager


def _measure(name: str, table: dict[str, Any]) -> MeasureOut:
    m = table[name]
    return MeasureOut(name=m.name, label=m.label, direction=m.direction)


def _ref(o: EpisodeOutcome) -> EpisodeRefOut:
    return EpisodeRefOut(key=o.config.key, seed=o.config.seed, human_speed_mps=o.config.human_speed_mps,
                         outcome=str(o.metrics.get("outcome", "")))


def _point_out(p: Point, outcomes: dict[str, EpisodeOutcome]) -> PointOut:
    return PointOut(setting=p.setting, on_front=p.on_front, episodes=p.episodes, failures=p.failures,
                    keys=list(p.keys), runs=[_ref(outcomes[k]) for k in p.keys if k in outcomes],
                    progress=SpreadOut(**p.progress.__dict__), safety=SpreadOut(**p.safety.__dict__))


def _job_out(manager: TuningManager, runtime: RuntimeDep, job: JobRecord, progress: str | None = None,
             safety: str | None = None) -> JobOut:
    """The job with its plot (measures None: chosen by ``pareto.choose_measures``)."""
    live_now = manager.progress(job.job_id)
    total_done = job.done + job.failed
    fraction = live_now.fraction if live_now is not None else (1.0 if job.total == 0 else total_done / job.total)
    live = runtime.params() if runtime.planner_name == job.spec.planner else {}
    names = [r.name for r in job.spec.ranges]
    outcomes = {o.config.key: o for _, o in manager.store.episodes(job.job_id)}
    x, y, points = job_plot(manager.store, job, progress, safety)
    return JobOut(
        id=job.job_id, status=job.status, spec=job.spec.model_dump(mode="json"), total=job.total,
        done=job.done, failed=job.failed, fraction=min(1.0, fraction),
        eta_s=live_now.eta_s if live_now is not None and job.status == "running" else None,
        created_s=job.created_s, started_s=job.started_s, finished_s=job.finished_s, error=job.error,
        progress_measure=_measure(x.name, PROGRESS), safety_measure=_measure(y.name, SAFETY),
        live={n: float(live[n]) for n in names if isinstance(live.get(n), int | float)},
        points=[_point_out(p, outcomes) for p in points],
    )


def _spec(body: TuningIn, runtime: RuntimeDep) -> TuningSpec:
    """The job's spec: defaults from the live runtime; a bad field is a 422 naming it."""
    live_planner = runtime.planner_name
    planner = body.planner or (live_planner if live_planner in PLANNERS and runtime.params() else "peek")
    scenario = body.scenario or str(runtime.backend.scenario_name or runtime.snapshot.scenario)
    base: dict[str, float] = {}
    if planner == live_planner and planner in PLANNERS:
        base = overrides_from(runtime.params(), default_params(planner))
    try:
        return TuningSpec(scenario=scenario, planner=planner, base_params=base, ranges=tuple(body.ranges),
                          seeds=tuple(body.seeds), human_speeds_mps=tuple(body.human_speeds_mps),
                          max_time_s=body.max_time_s)
    except ValidationError as exc:
        detail = []
        for error in exc.errors():
            loc = tuple(error.get("loc", ())) or ("ranges",)
            detail.append({"loc": ["body", *loc], "msg": str(error.get("msg", "invalid")),
                           "type": str(error.get("type", "value_error"))})
        raise HTTPException(status_code=422, detail=detail) from None


def _running(exc: JobRunning) -> JSONResponse:
    return JSONResponse(status_code=409, content={"detail": str(exc), "running": exc.job_id})


ProgressName = Annotated[str, Query(pattern="^(" + "|".join(PROGRESS) + ")$")]
SafetyName = Annotated[str, Query(pattern="^(" + "|".join(SAFETY) + ")$")]


@router.get("", response_model=JobsOut)
def list_jobs(conn: HTTPConnection) -> JobsOut:
    """Recent jobs, newest first, the running one's id, and the measures the plot can use."""
    manager = get_tuning(conn)
    jobs = [JobSummaryOut(id=j.job_id, status=j.status, scenario=j.spec.scenario, total=j.total, done=j.done,
                          created_s=j.created_s) for j in manager.store.list_jobs(limit=20)]
    return JobsOut(running=manager.running_id, jobs=jobs,
                   progress_measures=[_measure(n, PROGRESS) for n in PROGRESS],
                   safety_measures=[_measure(n, SAFETY) for n in SAFETY], defaults=_defaults())


def _defaults() -> DefaultsOut:
    ranges = [ParamRange(name=name, lo=lo, hi=hi, n=n) for name, lo, hi, n in DEFAULT_RANGES]
    return DefaultsOut(ranges=ranges, seeds=list(DEFAULT_SEEDS), progress_measures=list(DEFAULT_PROGRESS),
                       safety_measures=list(DEFAULT_SAFETY))


@router.post("", response_model=JobOut, status_code=201, responses={409: {"description": "a job is running"}})
def start_job(body: TuningIn, conn: HTTPConnection, runtime: RuntimeDep) -> JobOut | JSONResponse:
    """Start a job (other parameters: the live values now). 409 with ``running`` while one runs."""
    manager = get_tuning(conn)
    running = manager.running_id
    if running is not None:
        return _running(JobRunning(running))
    spec = _spec(body, runtime)
    try:
        job = manager.start(spec)
    except JobRunning as exc:
        return _running(exc)
    return _job_out(manager, runtime, job)


@router.get("/{job_id}", response_model=JobOut)
def get_job(job_id: JobId, conn: HTTPConnection, runtime: RuntimeDep, progress: ProgressName | None = None,
            safety: SafetyName | None = None) -> JobOut:
    """Progress, ETA and the points so far, scored by the measures asked for; without one, the first
    of ``defaults`` (``GET /api/tuning``) that tells the job's settings apart."""
    manager = get_tuning(conn)
    job = manager.store.get_job(job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"no tuning job {job_id!r}")
    return _job_out(manager, runtime, job, progress, safety)


@router.delete("/{job_id}", response_model=JobOut)
def cancel_job(job_id: JobId, conn: HTTPConnection, runtime: RuntimeDep) -> JobOut:
    """Cancel the running job (it keeps what finished and can be resumed); 409 if it is not running."""
    manager = get_tuning(conn)
    job = manager.store.get_job(job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"no tuning job {job_id!r}")
    if not manager.cancel(job_id):
        raise HTTPException(status_code=409, detail=f"tuning job {job_id} is {job.status}, not running")
    job = manager.store.get_job(job_id)
    assert job is not None
    return _job_out(manager, runtime, job)


@router.post("/{job_id}/resume", response_model=JobOut, responses={409: {"description": "not resumable"}})
def resume_job(job_id: JobId, conn: HTTPConnection, runtime: RuntimeDep) -> JobOut | JSONResponse:
    """Continue an interrupted or cancelled job with the episodes it lacks."""
    manager = get_tuning(conn)
    try:
        job = manager.resume(job_id)
    except KeyError:
        raise HTTPException(status_code=404, detail=f"no tuning job {job_id!r}") from None
    except JobRunning as exc:
        return _running(exc)
    except NotResumable as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return _job_out(manager, runtime, job)


def _close(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _find_episode(manager: TuningManager, job_id: str, body: EpisodeIn) -> EpisodeOutcome:
    """The job's finished episode of ``body``; 404 naming what is missing."""
    if manager.store.get_job(job_id) is None:
        raise HTTPException(status_code=404, detail=f"no tuning job {job_id!r}")
    for setting, outcome in manager.store.episodes(job_id):
        c = outcome.config
        if (c.seed == body.seed and _close(c.human_speed_mps, body.human_speed_mps)
                and setting.keys() == body.setting.keys()
                and all(_close(float(setting[k]), v) for k, v in body.setting.items())):
            return outcome
    raise HTTPException(status_code=404, detail=f"tuning job {job_id} has no finished episode of setting "
                                                f"{body.setting} with seed {body.seed} and walker speed "
                                                f"{body.human_speed_mps}")


@router.post("/{job_id}/recording", response_model=EpisodeRecordingOut,
             responses={404: {"description": "no such job or episode"},
                        429: {"description": "too many recordings running or waiting"},
                        504: {"description": "re-run too slow"}})
def record_episode(job_id: JobId, body: EpisodeIn, conn: HTTPConnection) -> EpisodeRecordingOut:
    """Record one episode of a job's point by running it again (deterministic), or reuse its file.

    Runs in FastAPI's threadpool; the episode itself runs in a low-priority child process, bounded in
    time (504 past it). At most ``app.web.tuning_recordings.MAX_REQUESTS`` requests run or wait at once
    (one re-run at a time); more get 429 at once, so they cannot take the threads other routes need. The answer's ``replay_url`` opens it in the replay page.
    """
    manager = get_tuning(conn)
    if manager.recordings is None:
        raise HTTPException(status_code=503, detail="episode recordings are not available")
    outcome = _find_episode(manager, job_id, body)
    try:
        rec = manager.recordings.record(outcome)
    except RecordBusy as exc:
        raise HTTPException(status_code=429, detail=str(exc), headers={"Retry-After": "5"}) from None
    except RecordTimeout as exc:
        raise HTTPException(status_code=504, detail=str(exc)) from None
    except RecordFailed as exc:
        raise HTTPException(status_code=500, detail=f"the episode's re-run failed: {exc}") from None
    return EpisodeRecordingOut(id=rec.rec_id, replay_url=f"/static/replay.html?rec={rec.rec_id}",
                               key=outcome.config.key, ticks=rec.ticks, outcome=rec.outcome,
                               stored_outcome=str(outcome.metrics.get("outcome", "")), note=rec.note,
                               reused=rec.reused)
