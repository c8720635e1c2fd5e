"""Small stand-ins for the app tests: a hallway backend and a planner with live params.

They keep the app tests fast and independent of the planner's tuning; the
tests that need the real simulator use ``sim.backend.SimBackend`` directly.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from backend import DriveStatus, GroundTruth, RobotBackend
from planner.state import (
    Command,
    FailsafeView,
    GridSpec,
    HumanTrack,
    Maneuver,
    Observation,
    PlanResult,
    RobotState,
    ScoredCandidate,
)


class HallwayBackend(RobotBackend):
    """A 20 m x 3 m hallway, a unicycle robot and one human standing far ahead."""

    name = "sim"
    # Plain attributes (tests set them) in place of the base's read-only episode properties.
    hallway_length_m: float | None = None
    hallway_width_m: float | None = None
    scenario_name: str | None = None
    seed: int | None = None
    done: bool = False
    outcome: str | None = None

    def __init__(self, human_x_m: float = 15.0, length_m: float = 20.0) -> None:
        super().__init__()
        self.hallway_length_m = length_m
        self.hallway_width_m = 3.0
        self.scenario_name = "fake-hallway"
        self.seed = 0
        self.done = False
        self.outcome = ""
        self.fault = ""
        self.human_x_m = human_x_m
        self.sent: list[Command] = []
        self.grid = GridSpec(-0.5, -1.7, 0.1, 34, int((length_m + 1.0) / 0.1))
        occ = np.zeros((self.grid.rows, self.grid.cols), dtype=bool)
        occ[:2, :] = True
        occ[-2:, :] = True
        occ[10:14, 60:64] = True  # a pillar at x ~ 5.6 m, y ~ -0.6 m
        self.occupied = occ
        self.reset()

    def reset(self, **kwargs: Any) -> None:
        self.seed = int(kwargs.get("seed", self.seed))
        self.robot = RobotState(1.0, 0.0, 0.0)
        self.goal: np.ndarray | None = None
        self.time_s = 0.0
        self.done = False

    def set_goal(self, xy: tuple[float, float] | None, tolerance_m: float | None = None) -> None:
        self.goal = None if xy is None else np.array(xy, dtype=float)

    @property
    def humans_W(self) -> np.ndarray:
        return np.array([[self.human_x_m, 0.0]])

    @property
    def human_radii_m(self) -> np.ndarray:
        return np.array([0.25])

    def truth(self) -> GroundTruth:
        return GroundTruth(self.humans_W, self.human_radii_m, np.zeros((1, 2)))

    def metrics(self) -> dict[str, Any]:
        return {"time_s": self.time_s, "distance_m": self.robot.x_m - 1.0, "collisions": 0}

    def _observe(self) -> Observation:
        xs, _ = self.grid.cell_centres()
        visible = np.broadcast_to(np.abs(xs - self.robot.x_m) < 6.0, (self.grid.rows, self.grid.cols))
        tracks: tuple[HumanTrack, ...] = ()
        if abs(self.human_x_m - self.robot.x_m) < 6.0:
            pos = np.array([self.human_x_m, 0.0])
            tracks = (HumanTrack(1, pos, np.zeros(2), np.tile(pos, (8, 1)), 0.1),)
        return Observation(
            time_s=self.time_s, robot=self.robot, goal_W=self.goal, tracks=tracks,
            grid=self.grid, static_occupied=self.occupied, visible=visible.copy(),
        )

    def _send(self, command: Command) -> None:
        self.sent.append(command)
        self.robot = RobotState(self.robot.x_m, self.robot.y_m, self.robot.theta_rad,
                                command.v_mps, command.omega_radps)

    def _advance(self, dt_s: float) -> None:
        r = self.robot
        theta = r.theta_rad + r.omega_radps * dt_s
        self.robot = RobotState(r.x_m + r.v_mps * math.cos(theta) * dt_s,
                                r.y_m + r.v_mps * math.sin(theta) * dt_s, theta,
                                r.v_mps, r.omega_radps)
        self.time_s += dt_s

    def _status(self) -> DriveStatus:
        return DriveStatus(state="fault", faults=(self.fault,)) if self.fault else DriveStatus()

    def _reset_faults(self) -> None:
        self.fault = ""


class FakeParams(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    alpha_peek: float = Field(default=0.3, gt=0.0, le=1.0, allow_inf_nan=False)
    eps_peek: float = Field(default=0.1, ge=0.0, allow_inf_nan=False)
    c1: float = Field(default=1.0, ge=0.0, allow_inf_nan=False)
    c2: float = Field(default=10.0, ge=0.0, allow_inf_nan=False)
    c3: float = Field(default=1.0, ge=0.0, allow_inf_nan=False)


class GoalPlanner:
    """Drives at ``speed`` towards the goal; a fan of straight candidates for display."""

    name = "fake"

    def __init__(self, speed_mps: float = 1.0) -> None:
        self.params = FakeParams()
        self.speed = speed_mps
        self.fail = False
        #: seconds each plan takes (tests set it to miss the tick's deadline)
        self.delay_s = 0.0
        self.plans = 0

    def set_params(self, params: FakeParams) -> None:
        self.params = params

    def reset(self) -> None:
        self.plans = 0

    def plan(self, obs: Observation) -> PlanResult:
        self.plans += 1
        if self.delay_s > 0.0:
            time.sleep(self.delay_s)
        if self.fail:
            raise RuntimeError("planner blew up")
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        r = obs.robot
        heading = math.atan2(obs.goal_W[1] - r.y_m, obs.goal_W[0] - r.x_m)
        omega = float(np.clip(2.0 * math.remainder(heading - r.theta_rad, math.tau), -1, 1))
        cands = []
        for w in (-0.4, 0.0, 0.4):
            t = np.arange(11) * 0.2
            states = np.stack([r.x_m + self.speed * t, r.y_m + w * t, np.zeros(11),
                               np.full(11, self.speed), np.full(11, w)], axis=1)
            terms = {"goal": abs(w) + 1.0, "static": 0.0, "rho": self.params.alpha_peek}
            cands.append(ScoredCandidate(states, terms, sum(terms.values())))
        predicted = np.zeros((len(obs.tracks), 4, 10, 2))
        for i, h in enumerate(obs.tracks):
            predicted[i] = h.position_W
        return PlanResult(
            command=Command(self.speed, omega), maneuver=Maneuver.CRUISE, chosen=cands[1],
            candidates=tuple(cands), predicted_W=predicted, psi_W=np.zeros((5, 10, 2)) + 8.0,
            compute_ms=1.0, failsafe=fake_failsafe(r, self.speed),
        )


def fake_failsafe(robot: RobotState, speed_mps: float) -> FailsafeView:
    """A fail-safe view for display: braking to rest straight ahead at 2 m/s^2, and a front of
    five cells 3 m ahead across the hallway."""
    t = np.linspace(0.0, speed_mps / 2.0 + 0.1, 6)
    along = speed_mps * t - np.maximum(0.0, t - 0.1) ** 2
    path = np.stack([robot.x_m + along, np.full_like(t, robot.y_m)], axis=1)
    front = np.stack([np.full(5, robot.x_m + 3.0), np.linspace(-1.0, 1.0, 5)], axis=1)
    grid = GridSpec(robot.x_m - 1.0, -1.5, 0.1, 30, 60)
    return FailsafeView(
        v_bound_mps=1.25, running_contingency=False, admissible=3, contingency_W=path, contingency_t_s=t,
        field_grid=grid, travel_time_s=np.ones((30, 60), dtype=np.float32), cap_s=2.0, front_W=front,
    )
