"""REST request and response models of the dashboard API.

The API operates the peek-and-pass planner of Sharma & How ("Look Before You
Leap", MIT). Requests forbid unknown fields and are strict: numbers must be
JSON numbers (not ``true`` or ``"1"``), finite and within bounds, so a typo,
a NaN or a bool is a 422 naming the field instead of a silent default or a
drive at 1 m/s.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

#: a coordinate in the hallway frame W [m]: finite, within 10 km of the origin
CoordinateM = Annotated[float, Field(ge=-1.0e4, le=1.0e4, allow_inf_nan=False)]


class Request(BaseModel):
    """Base of every request body: unknown fields refused, no type coercion."""

    model_config = ConfigDict(extra="forbid", strict=True)


class Point(Request):
    """A position in the hallway frame W [m] (x along the hallway, y across it)."""

    x: CoordinateM
    y: CoordinateM


class MissionCreate(Request):
    goal: Point
    tolerance_m: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 0.5


class MissionOut(BaseModel):
    id: str
    goal: Point
    tolerance_m: float
    status: Literal["queued", "active", "succeeded", "failed", "cancelled"]
    demo: bool
    created_s: float
    started_s: float | None
    finished_s: float | None
    reason: str


class ModeIn(Request):
    mode: Literal["auto", "teleop"]


class ModeOut(BaseModel):
    mode: Literal["auto", "teleop"]
    on_hold: bool


class TeleopIn(Request):
    """A hold-to-drive twist, valid for the teleop timeout (0.5 s by default)."""

    v: Annotated[float, Field(ge=-10.0, le=10.0, allow_inf_nan=False)]
    omega: Annotated[float, Field(ge=-10.0, le=10.0, allow_inf_nan=False)]


class TeleopOut(BaseModel):
    accepted: bool
    valid_for_s: float
    mode: Literal["auto", "teleop"]
    estop: bool


class EstopOut(BaseModel):
    estop: bool
    reason: str
    on_hold: bool


class Twist(BaseModel):
    v: float
    omega: float


class RobotOut(BaseModel):
    x: float
    y: float
    theta: float
    v: float
    omega: float


class DriveOut(BaseModel):
    state: str
    faults: list[str]
    details: dict[str, Any]


class HeldOut(BaseModel):
    """What holds the robot this tick (it cannot move)."""

    kind: Literal["estop", "fault", "hold", "timeout"]
    """``estop``: latched e-stop; ``fault``: an active fault (drive, planner, deadline misses,
    backend); ``hold``: waiting for Auto / resume after a fault, an e-stop or a reset;
    ``timeout``: no fresh command from the driving source (teleop silence)."""
    reason: str


class DegradedOut(BaseModel):
    """The soft search shrunk because ticks ran late (``app.runtime.soft_search``); the fail-safe's
    admissibility test still ran on every candidate."""

    level: int
    """1 (halved) to 3 (an eighth)."""
    shrunk: dict[str, int]
    """Each shrunk parameter's value this tick (of ``psi_samples``, ``prediction_samples``, ``branch_turn_levels``)."""
    configured: dict[str, int]
    """The same parameters as set (what ``GET /api/params`` shows)."""
    smoothed_ms: float
    """The smoothed tick time that set the level [ms]."""
    reason: str


class StateOut(BaseModel):
    """The latest tick as seen by operators."""

    seq: int
    time_s: float | None
    backend: str
    scenario: str
    robot: RobotOut | None
    mode: Literal["auto", "teleop"]
    estop: bool
    on_hold: bool
    hold_reason: str = ""
    """Why the planner waits for Auto / resume (a fault, a reset, an e-stop); '' when not on hold."""
    maneuver: str
    reason: str
    cost_terms: dict[str, float] = Field(default_factory=dict)
    """The chosen plan's cost, one weighted entry per critic (e.g. goal, heading, static,
    human, contact, rho for the peek planner), in summation order; empty when stopped."""
    command: Twist | None
    source: str
    safety: list[str]
    mission: MissionOut | None
    metrics: dict[str, Any]
    planner: str
    predictor: str
    drive: DriveOut
    faults: list[str]
    rate_hz: float
    tick_ms: float
    compute_ms: float
    warnings: list[str] = []
    """Recent warnings, oldest first: each planner deadline miss (a run of them is a fault)."""
    deadline_misses: int = 0
    """Planner deadline misses since start."""
    held: HeldOut | None = None
    """What holds the robot this tick; null when it may move (``source`` is then planner or teleop)."""
    demo: bool = False
    """Whether the demo runs (an operator goal turns it off; ``PUT /api/demo`` turns it back on)."""
    failsafe_v_bound_mps: float | None = None
    """The fail-safe's speed bound at the robot's pose this tick [m/s]: the planner's test, else the
    governor's (null when neither ran)."""
    governor_clips: int = 0
    """Ticks where the governor's fail-safe changed the command (teleop included)."""
    governor_admitted_clips: int = 0
    """Of those, ticks where the planner's own fail-safe had admitted its plan (the same law: about 0)."""
    degraded: DegradedOut | None = None
    """The soft search shrunk this tick because ticks ran late; null: planned with the parameters as set."""


class HealthOut(BaseModel):
    """``starting`` until the control loop's first tick; ``degraded`` when the loop is down,
    the robot is held (fault, e-stop, hold, timeout), or run history lost something."""

    status: Literal["starting", "ok", "degraded"]
    loop_running: bool
    seq: int
    backend: str
    viser_port: int | None
    reasons: list[str] = Field(default_factory=list)
    """Why the status is ``starting`` or ``degraded`` (empty when ``ok``)."""


class ParamsOut(BaseModel):
    planner: str
    version: int
    params: dict[str, Any]


class PlannerIn(Request):
    name: str


class PlannerOut(BaseModel):
    name: str
    available: list[str]


class ScenariosOut(BaseModel):
    scenarios: list[str]
    current: str


class SimResetIn(Request):
    scenario: str | None = None
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] | None = None
    human_speed: Annotated[float, Field(ge=0.0, le=5.0, allow_inf_nan=False)] | None = None
    width_m: Annotated[float, Field(gt=0.5, le=20.0, allow_inf_nan=False)] | None = None
    density: Annotated[float, Field(ge=0.0, le=50.0, allow_inf_nan=False)] | None = None
    demo: bool | None = None


class DemoIn(Request):
    on: bool


class DemoOut(BaseModel):
    on: bool
    """Whether the demo is on; a lap starts when nothing else is queued and the robot can move."""


class SimResetOut(BaseModel):
    scenario: str
    reset: bool
