"""The simulated robot: a unicycle that follows twist commands under its limits.

Dynamics as in the planner (DESIGN.md §2, Sharma & How §IV):
``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``. Commands are
tracked with bounded linear and angular acceleration and clipped to the
profile's speed and turn-rate limits. Two profiles: ``default`` (top speed
3 m/s, the paper's simulation robot) and ``hardware`` (1 m/s, the paper's
hardware experiments).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.state import Command, RobotState


@dataclass(frozen=True)
class RobotProfile:
    """Limits and size of a robot.

    Attributes:
        name: profile name.
        v_max_mps: top forward speed [m/s].
        v_min_mps: most negative (reverse) speed [m/s], <= 0.
        a_max_mps2: linear acceleration limit [m/s^2].
        omega_max_radps: turn-rate limit [rad/s].
        alpha_max_radps2: angular acceleration limit [rad/s^2].
        radius_m: body radius [m].
    """

    name: str = "default"
    v_max_mps: float = 3.0
    v_min_mps: float = 0.0
    a_max_mps2: float = 2.0
    omega_max_radps: float = 2.0
    alpha_max_radps2: float = 6.0
    radius_m: float = 0.3

    def __post_init__(self) -> None:
        if not self.v_max_mps > 0:
            raise ValueError(f"v_max_mps must be > 0, got {self.v_max_mps}")
        if self.v_min_mps > 0:
            raise ValueError(f"v_min_mps must be <= 0, got {self.v_min_mps}")
        for name in ("a_max_mps2", "omega_max_radps", "alpha_max_radps2", "radius_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


PROFILES: dict[str, RobotProfile] = {
    "default": RobotProfile(),
    "hardware": RobotProfile(
        name="hardware",
        v_max_mps=1.0,
        a_max_mps2=1.0,
        omega_max_radps=1.5,
        alpha_max_radps2=4.0,
        radius_m=0.3,
    ),
}


def _approach(current: float, target: float, max_step: float) -> float:
    return current + float(np.clip(target - current, -max_step, max_step))


class SimRobot:
    """Integrates commands for one robot.

    Args:
        profile: limits and size.
        state: initial state.
    """

    def __init__(self, profile: RobotProfile, state: RobotState) -> None:
        self.profile = profile
        self.state = state
        self.command = Command.stop()

    def set_command(self, command: Command) -> None:
        """Store the twist to track from now on."""
        self.command = command

    def step(self, dt_s: float) -> None:
        """Advance by ``dt_s`` [s]: accelerate towards the command, then integrate."""
        p = self.profile
        s = self.state
        v_target = float(np.clip(self.command.v_mps, p.v_min_mps, p.v_max_mps))
        w_target = float(np.clip(self.command.omega_radps, -p.omega_max_radps, p.omega_max_radps))
        v = _approach(s.v_mps, v_target, p.a_max_mps2 * dt_s)
        w = _approach(s.omega_radps, w_target, p.alpha_max_radps2 * dt_s)
        # Exact unicycle arc for constant (v, w) over the step.
        theta = s.theta_rad
        if abs(w) > 1e-9:
            theta_new = theta + w * dt_s
            x = s.x_m + v / w * (np.sin(theta_new) - np.sin(theta))
            y = s.y_m - v / w * (np.cos(theta_new) - np.cos(theta))
        else:
            theta_new = theta
            x = s.x_m + v * np.cos(theta) * dt_s
            y = s.y_m + v * np.sin(theta) * dt_s
        theta_new = float((theta_new + np.pi) % (2 * np.pi) - np.pi)
        self.state = RobotState(float(x), float(y), theta_new, v, w)

    @property
    def position_W(self) -> np.ndarray:
        """``(2,)`` [m]."""
        return np.array([self.state.x_m, self.state.y_m])

    @property
    def velocity_W(self) -> np.ndarray:
        """``(2,)`` [m/s]."""
        s = self.state
        return np.array([s.v_mps * np.cos(s.theta_rad), s.v_mps * np.sin(s.theta_rad)])
