"""The typed messages of ``WS /ws/stream``: one ``StreamFrame`` per tick, a ``GridMessage`` when the grid changes.

The dashboard of the peek-and-pass planner (Sharma & How, "Look Before You
Leap") draws these; ``recording.frames`` builds them from the loop's snapshots and
``GET /api/stream/schema`` publishes their JSON Schema. Units: metres, seconds,
radians, m/s, except the bulk position arrays whose keys end in ``_cm``
(integer centimetres, to keep the frame small and fast to encode).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

#: a position ``[x, y]`` in integer centimetres
PointCm = tuple[int, int]


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid")


class HallwayOut(_Message):
    length: float = Field(description="hallway length [m]")
    width: float = Field(description="hallway width [m]")


class MissionOut(_Message):
    id: str
    goal: tuple[float, float] = Field(description="goal position [m]")
    status: str
    demo: bool


class HeldOut(_Message):
    kind: Literal["estop", "fault", "hold", "timeout"] = Field(
        description="estop: e-stop latched; fault: an active fault; hold: waiting for Auto / resume; "
                    "timeout: no fresh command from the driving source")
    reason: str = Field(description="the safety governor's reason")


class CommandOut(_Message):
    v: float = Field(description="commanded forward speed [m/s]")
    omega: float = Field(description="commanded turn rate [rad/s]")


class RobotOut(_Message):
    x: float = Field(description="[m]")
    y: float = Field(description="[m]")
    theta: float = Field(description="heading [rad]")
    v: float = Field(description="forward speed [m/s]")
    omega: float = Field(description="turn rate [rad/s]")
    radius: float = Field(description="body radius [m]")


class HumanOut(_Message):
    id: int = Field(description="track id")
    x: float = Field(description="[m]")
    y: float = Field(description="[m]")
    vx: float = Field(description="[m/s]")
    vy: float = Field(description="[m/s]")
    r: float = Field(description="body radius [m]")


class FailsafeOut(_Message):
    """The planner's fail-safe test of the tick (``planner.state.FailsafeView``), for drawing."""

    running: bool = Field(description="no candidate passed: the stored contingency is being executed")
    admissible: int = Field(description="how many candidates passed the test")
    contingency_cm: list[PointCm] = Field(
        description="the stored contingency: the chosen candidate's tick, then braking to rest [cm]")
    front_cm: list[PointCm] = Field(
        description="the reachable front now: cells a hidden person may already occupy, on their border [cm]")


class DegradedOut(_Message):
    """The soft search shrunk because ticks ran late (``app.runtime.soft_search``); the fail-safe's
    admissibility test still ran on every candidate."""

    level: int = Field(description="1 (halved) to 3 (an eighth)")
    shrunk: dict[str, int] = Field(description="each shrunk parameter's value this tick (of psi_samples, "
                                   "prediction_samples, branch_turn_levels)")
    configured: dict[str, int] = Field(description="the same parameters as set (what `params` shows)")
    smoothed_ms: float = Field(description="the smoothed tick time that set the level [ms]")
    reason: str


class CandidateOut(_Message):
    xy_cm: list[PointCm] = Field(description="rollout positions, steps 0..T [cm]")
    total: float | None = Field(description="total cost J (null when not finite)")
    terms: dict[str, float | None] = Field(description="J broken into its critics' terms")


class StreamFrame(_Message):
    """One control tick as the dashboard sees it."""

    type: Literal["frame"] = "frame"
    seq: int = Field(description="tick counter")
    wall: float = Field(description="epoch time of publishing [s]")
    t: float | None = Field(description="backend time [s] (null without an observation)")
    scenario: str
    hallway: HallwayOut | None
    mode: str = Field(description="auto or teleop")
    estop: bool = Field(description="e-stop latched")
    faults: list[str]
    drive: str = Field(description="drive state")
    planner: str
    predictor: str
    params: dict[str, Any] = Field(description="planner parameters in effect")
    params_version: int
    maneuver: str
    reason: str = Field(description="why the planner stopped or fell back ('' when all is well)")
    compute_ms: float
    tick_ms: float
    rate_hz: float
    metrics: dict[str, bool | int | float | str | None]
    grid_version: int = Field(description="version of the latest grid message")
    held: HeldOut | None = Field(default=None, description="what holds the robot (null: it may move); "
                                 "the plan is then not what drives it")
    demo: bool = Field(default=False, description="whether the demo runs")
    degraded: DegradedOut | None = Field(
        default=None, description="the soft search shrunk this tick because ticks ran late (null: planned "
        "with the parameters as set)")
    mission: MissionOut | None
    command: CommandOut | None = None
    source: str | None = Field(default=None, description="who commanded: planner, teleop, ...")
    safety: list[str] = Field(default_factory=list, description="governor decisions this tick")
    nearest_human_m: float | None = None
    failsafe_v_bound_mps: float | None = Field(
        default=None, description="the fail-safe's speed bound at the robot's pose this tick [m/s] (the planner's "
        "test, else the governor's; null when neither ran)")
    governor_clipped: bool = Field(default=False, description="the governor's fail-safe changed the command this tick")
    failsafe: FailsafeOut | None = Field(default=None, description="the planner's fail-safe test (null when off)")
    robot: RobotOut | None = None
    goal: tuple[float, float] | None = None
    humans: list[HumanOut] = Field(default_factory=list, description="seen (tracked) humans")
    laser_cm: list[PointCm] = Field(default_factory=list, description="decimated laser hits [cm]")
    truth: list[tuple[float, float, float]] = Field(
        default_factory=list, description="simulator ground truth: every human's [x, y, radius] [m]"
    )
    predicted_cm: list[list[list[PointCm]]] | None = Field(
        default=None, description="predicted samples (H, S', T', 2) [cm]"
    )
    psi_cm: list[list[PointCm]] | None = Field(
        default=None, description="hypothetical-human rollouts Psi (P', T', 2) [cm]"
    )
    candidates: list[CandidateOut] = Field(description="the best candidates, best first")
    chosen: CandidateOut | None


class GridMessage(_Message):
    """The planner's costmap and the visibility map, one pixel per cell.

    ``png`` is an RGB PNG (base64), row 0 at ``origin[1]``: R = the planner's
    static cost p_coll^0 times 255 (255 in the lethal zone), G = 255 where the
    sensors see the cell now (Y(t)), B = 255 on occupied cells (static map and
    laser hits no track explains).
    """

    type: Literal["grid"] = "grid"
    version: int
    origin: tuple[float, float] = Field(description="[x, y] of the grid's corner [m]")
    resolution: float = Field(description="cell size [m]")
    rows: int
    cols: int
    png: str = Field(description="base64 RGB PNG, rows x cols")


def stream_schema() -> dict[str, Any]:
    """JSON Schema of both message kinds (``oneOf`` on ``type``)."""
    frame = StreamFrame.model_json_schema()
    grid = GridMessage.model_json_schema()
    defs = {**frame.pop("$defs", {}), **grid.pop("$defs", {})}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "peekpass stream message",
        "oneOf": [{"$ref": "#/$defs/StreamFrame"}, {"$ref": "#/$defs/GridMessage"}],
        "$defs": {**defs, "StreamFrame": frame, "GridMessage": grid},
    }
