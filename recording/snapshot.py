"""The immutable per-tick snapshot and the helpers that fill it.

The control loop of ``app.runtime.loop`` (running the peek-and-pass planner of
Sharma & How, "Look Before You Leap", MIT) publishes one ``Snapshot`` per
tick; REST routes, the stream and the viser view read only snapshots, so they
never wait for the loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel

from backend import DriveStatus
from planner.state import Observation, Planner, PlanResult, PredictingPlanner, TunablePlanner
from recording.mission import Mission
from safety import Decision, Held, Mode, Source

#: called with every new snapshot, from the loop thread; must return quickly.
Subscriber = Callable[["Snapshot"], None]


@dataclass(frozen=True)
class Degraded:
    """What the soft search was shrunk to this tick (``app.runtime.soft_search``).

    Attributes:
        level: 1 (halved) .. ``MAX_LEVEL``.
        shrunk: each shrunk field's value this tick, e.g. ``{"psi_samples": 128, ...}``.
        configured: the same fields as the operator set them.
        smoothed_ms: the smoothed tick time that set the level [ms].
        reason: one line for operators.
    """

    level: int
    shrunk: dict[str, int]
    configured: dict[str, int]
    smoothed_ms: float
    reason: str


@dataclass(frozen=True)
class Snapshot:
    """Everything one tick produced; never mutated after publishing.

    Attributes:
        seq: tick counter.
        wall_s: epoch time when it was published [s].
        obs: the observation the planner saw (None before the first tick or on a backend error).
        plan: the planner's result.
        decision: what the safety governor sent.
        mode: ``auto`` or ``teleop``.
        estop: e-stop latched.
        drive: drive status from the backend.
        faults: active faults (drive, planner, backend).
        mission: the active mission, if any.
        metrics: live episode metrics (simulator).
        params: planner parameters in effect; ``params_version`` counts their changes.
        planner: active planner name; ``predictor``: predictor in use.
        truth: simulator ground truth for display (all humans, seen or not).
        tick_ms: time the tick took to compute [ms]; ``rate_hz``: measured loop rate.
        held: what holds the robot this tick (e-stop, fault, hold, timeout), None when it may move.
        demo: whether the demo is on.
        frame: the stream frame, JSON-encoded once for every client.
        grid: the costmap/visibility grid message, JSON-encoded; ``grid_version`` changes with it.
        degraded: how the soft search was shrunk this tick because ticks ran late (None: as set).
    """

    seq: int
    wall_s: float
    obs: Observation | None
    plan: PlanResult
    decision: Decision | None
    mode: Mode
    estop: bool
    drive: DriveStatus
    faults: tuple[str, ...]
    mission: Mission | None
    metrics: dict[str, Any]
    params: dict[str, Any]
    params_version: int
    planner: str
    predictor: str
    scenario: str
    truth: dict[str, Any] = field(default_factory=dict)
    tick_ms: float = 0.0
    rate_hz: float = 0.0
    held: Held | None = None
    demo: bool = False
    frame: bytes = b""
    grid: bytes = b""
    grid_version: int = 0
    degraded: Degraded | None = None


def planner_params_model(planner: Planner) -> BaseModel | None:
    """The planner's parameter model (pydantic), or None for a planner without one."""
    return planner.params if isinstance(planner, TunablePlanner) else None


def planner_params(planner: Planner) -> dict[str, Any]:
    params = planner_params_model(planner)
    if params is None:
        return {}
    dumped: dict[str, Any] = params.model_dump()
    return dumped


def plain_metrics(values: Any) -> dict[str, Any]:
    """Metrics as JSON-ready Python scalars (numpy scalars unwrapped, non-finite -> None)."""
    out: dict[str, Any] = {}
    for key, value in dict(values).items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        if value is None or isinstance(value, bool | int | float | str):
            out[str(key)] = value
    return out


def predictor_name(planner: Planner, plan: PlanResult) -> str:
    """The predictor of the planner's last prediction ("" for a planner that does not predict)."""
    return planner.predictor_name if isinstance(planner, PredictingPlanner) else ""


def source_label(decision: Decision | None) -> str:
    """The decision's source as text (``"none"`` before the first tick)."""
    return "none" if decision is None else Source(decision.source).value
