"""Typed state that crosses stage boundaries: observation in, command and plan out.

All positions are in the world frame ``W`` (x along the hallway, y across it,
origin at the hallway's start on its centre line), in metres; angles in radians,
counter-clockwise from +x; velocities in m/s and rad/s; times in seconds.

These types are the contract between the backends (simulator, CAN driver), the
planners and the app. They are frozen; arrays inside them must not be mutated
after construction.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np
from pydantic import BaseModel


@dataclass(frozen=True)
class RobotState:
    """Unicycle state of the robot in the world frame."""

    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float = 0.0
    omega_radps: float = 0.0

    @property
    def position_W(self) -> np.ndarray:
        """Position ``(2,)`` [m]."""
        return np.array([self.x_m, self.y_m])


@dataclass(frozen=True)
class Command:
    """A twist command for a differential-drive base."""

    v_mps: float
    omega_radps: float

    @staticmethod
    def stop() -> Command:
        return Command(0.0, 0.0)

    def is_finite(self) -> bool:
        return bool(np.isfinite(self.v_mps) and np.isfinite(self.omega_radps))


@dataclass(frozen=True)
class HumanTrack:
    """A human the robot currently sees.

    Attributes:
        track_id: stable id while the human stays tracked.
        position_W: ``(2,)`` [m].
        velocity_W: ``(2,)`` [m/s].
        history_W: ``(K, 2)`` [m], oldest first, newest last (== position),
            sampled every ``history_dt_s``.
        history_dt_s: spacing of ``history_W`` [s].
        radius_m: body radius [m].
    """

    track_id: int
    position_W: np.ndarray
    velocity_W: np.ndarray
    history_W: np.ndarray
    history_dt_s: float
    radius_m: float = 0.25


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a 2D grid: cell ``(row, col)`` covers
    ``x in [origin_x + col*res, origin_x + (col+1)*res)`` and
    ``y in [origin_y + row*res, origin_y + (row+1)*res)``."""

    origin_x_m: float
    origin_y_m: float
    resolution_m: float
    rows: int
    cols: int

    def world_to_cell(self, xy_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map points ``(..., 2)`` [m] to integer ``(row, col)`` index arrays (unclipped)."""
        xy = np.asarray(xy_W, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_x_m) / self.resolution_m).astype(np.int64)
        row = np.floor((xy[..., 1] - self.origin_y_m) / self.resolution_m).astype(np.int64)
        return row, col

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centre coordinates: ``x (cols,)`` and ``y (rows,)`` [m]."""
        x = self.origin_x_m + (np.arange(self.cols) + 0.5) * self.resolution_m
        y = self.origin_y_m + (np.arange(self.rows) + 0.5) * self.resolution_m
        return x, y

    def contains(self, xy_W: np.ndarray) -> np.ndarray:
        row, col = self.world_to_cell(xy_W)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)


@dataclass(frozen=True)
class Observation:
    """Everything a planner may know at one tick.

    Attributes:
        time_s: backend time [s].
        robot: robot state (from the simulator, or wheel odometry on hardware).
        goal_W: ``(2,)`` [m] goal position, or None when there is no mission.
        tracks: humans currently seen.
        grid: geometry of ``static_occupied`` and ``visible``.
        static_occupied: ``(rows, cols)`` bool, the known global map (walls, fixed obstacles).
        visible: ``(rows, cols)`` bool, cells the sensors see right now (Y(t)).
        laser_W: ``(N, 2)`` [m] lidar hit points this tick (walls and bodies).
        robot_radius_m: robot body radius [m].
        v_max_mps: robot top speed of the active profile [m/s].
        route_W: ``(K, 2)`` [m] the robot's route from start to goal when it bends
            (``goal_W`` is then its current waypoint), else None.
        brake_mps2: the braking limit of the active profile [m/s^2], or None when the backend
            does not say (the planner's ``a_brake_mps2``; the lower of the two wins).
    """

    time_s: float
    robot: RobotState
    goal_W: np.ndarray | None
    tracks: tuple[HumanTrack, ...]
    grid: GridSpec
    static_occupied: np.ndarray
    visible: np.ndarray
    laser_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robot_radius_m: float = 0.3
    v_max_mps: float = 3.0
    route_W: np.ndarray | None = None
    brake_mps2: float | None = None


class Maneuver(StrEnum):
    """What the chosen plan does, read off the plan and the scene (never decides)."""

    CRUISE = "CRUISE"
    FOLLOW = "FOLLOW"
    PEEK = "PEEK"
    PASS = "PASS"
    MERGE = "MERGE"
    STOP = "STOP"


@dataclass(frozen=True)
class ScoredCandidate:
    """One candidate trajectory with its cost broken into named terms.

    Attributes:
        states: ``(T+1, 5)`` rollout rows ``(x, y, theta, v, omega)``.
        terms: term name -> weighted value; ``total`` is their sum.
    """

    states: np.ndarray
    terms: dict[str, float]
    total: float


@dataclass(frozen=True)
class FailsafeView:
    """The fail-safe test of one tick as plain arrays, for display (``planner.failsafe``).

    Attributes:
        v_bound_mps: ``failsafe_v_bound_mps``: the highest speed at which the robot, at its pose
            and turn rate, could drive for a tick and then brake to rest ahead of every hidden
            person (docs/PLANNER.md, "Fail-safe") [m/s].
        running_contingency: no candidate passed: the stored contingency is being executed.
        admissible: how many candidates passed.
        contingency_W: ``(K, 2)`` [m] the contingency the robot runs if nothing passes next tick
            (the chosen candidate's tick, then braking; while one runs, what is left of it).
        contingency_t_s: ``(K,)`` [s] time of each point from this observation.
        field_grid: geometry of ``travel_time_s``.
        travel_time_s: ``(rows, cols)`` float32 [s] T(p), a lower bound on the earliest time a
            hidden person can touch the robot's disc centred at p, capped at ``cap_s``.
        cap_s: the longest contingency [s]: ``travel_time_s == cap_s`` means no hidden person
            gets there within it.
        front_W: ``(F, 2)`` [m] the reachable front now: cells where T = 0 that border T > 0.
    """

    v_bound_mps: float
    running_contingency: bool
    admissible: int
    contingency_W: np.ndarray
    contingency_t_s: np.ndarray
    field_grid: GridSpec
    travel_time_s: np.ndarray
    cap_s: float
    front_W: np.ndarray


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns each tick.

    Attributes:
        command: the twist to execute now.
        maneuver: the label of the chosen plan.
        chosen: the chosen candidate (None when stopping for a reason).
        candidates: the best few candidates, best first, for display.
        predicted_W: ``(H, S, T, 2)`` [m] predicted human samples used, or None.
        psi_W: ``(P, T, 2)`` [m] hypothetical-human rollouts used, or None.
        reason: why the planner stopped or fell back, empty when all is well.
        compute_ms: planning time [ms].
        extras: named scalars of the tick (risk terms, counts, stage times).
        failsafe: the fail-safe test of the tick for display (None when off or not run).
    """

    command: Command
    maneuver: Maneuver
    chosen: ScoredCandidate | None = None
    candidates: tuple[ScoredCandidate, ...] = ()
    predicted_W: np.ndarray | None = None
    psi_W: np.ndarray | None = None
    reason: str = ""
    compute_ms: float = 0.0
    extras: dict[str, float] = field(default_factory=dict)
    failsafe: FailsafeView | None = None

    @staticmethod
    def stopped(reason: str) -> PlanResult:
        return PlanResult(command=Command.stop(), maneuver=Maneuver.STOP, reason=reason)


@runtime_checkable
class Planner(Protocol):
    """A planner is a function of its inputs: observation in, plan out.

    ``plan`` must never raise into the control loop: on any failure it returns
    ``PlanResult.stopped(reason)``. ``reset`` clears per-episode memory.
    """

    name: str

    def plan(self, obs: Observation) -> PlanResult: ...

    def reset(self) -> None: ...


#: A planner's own parameter model: a frozen, validating pydantic model (``PlannerParams`` for the peek family).
P = TypeVar("P", bound=BaseModel)


@runtime_checkable
class TunablePlanner(Planner, Protocol[P]):
    """A planner whose parameters can change between ticks, through one validated model.

    ``params`` is the model the next ``plan`` uses. ``set_params`` takes a model already
    validated by its caller (built with ``PlannerParams.with_changes`` or the model's own
    ``model_validate``) and swaps it in for the next ``plan``: it does not validate again.
    A planner may still refuse a model it cannot run (e.g. a predictor that fails to load)
    by raising before the swap; the old model then stays.
    """

    @property
    def params(self) -> P: ...

    def set_params(self, params: P) -> None: ...


@runtime_checkable
class PredictingPlanner(Planner, Protocol):
    """A planner that says which human predictor produced its last prediction."""

    predictor_name: str


def validated_changes(params: P, changes: Mapping[str, object]) -> P:
    """A validated copy of ``params`` with ``changes`` applied (the one validation of a change).

    Raises: pydantic.ValidationError naming the offending field (unknown names included when
    the model forbids extra fields).
    """
    merged = params.model_dump()
    merged.update(changes)
    return type(params).model_validate(merged)


def check_numbers(
    params: Any,
    *,
    zero_ok: Collection[str] | bool = (),
    fractions: Collection[str] = (),
    skip: Collection[str] = (),
) -> None:
    """Refuse a parameter dataclass whose numbers are out of range (the baselines' and follow's ``__post_init__``).

    Every number field (``bool`` and other types are left alone) must be > 0, or >= 0 where
    ``zero_ok`` names it (True: every field), or in [0, 1] where ``fractions`` names it; the
    fields in ``skip`` the caller checks itself. NaN is refused everywhere.

    Raises: ValueError naming the first field out of range and its value.
    """
    for f in fields(params):
        value = getattr(params, f.name)
        if f.name in skip or isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if f.name in fractions:
            ok, rule = 0.0 <= value <= 1.0, "in [0, 1]"
        elif zero_ok is True or (zero_ok is not False and f.name in zero_ok):
            ok, rule = value >= 0, ">= 0"
        else:
            ok, rule = value > 0, "> 0"
        if not ok:
            raise ValueError(f"{f.name} must be {rule}, got {value}")
