"""Differential-drive kinematics: twist <-> wheel speeds, saturation, odometry.

The planner of Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", plans unicycle twists
``(v, omega)``; a differential-drive base realises them with two wheels
(Siegwart, Nourbakhsh & Scaramuzza, "Introduction to Autonomous Mobile Robots",
sec. 3.2):

    w_left  = (v - omega * b / 2) / r        w_right = (v + omega * b / 2) / r
    v = r (w_right + w_left) / 2             omega = r (w_right - w_left) / b

with wheel radius ``r`` [m] and track width ``b`` [m]. A motor turns
``gear_ratio`` times per wheel turn, and a per-side sign (+1/-1) handles motors
mounted mirrored. Saturation scales both wheels by one factor, so the path's
curvature ``omega / v`` is kept and only the speed along it drops.
Odometry integrates wheel travel with the exact arc of a constant twist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.state import Command, RobotState

TURN_RAD = 2.0 * math.pi
"""Radians per turn."""


@dataclass(frozen=True)
class DiffDriveGeometry:
    """Wheel geometry and motor mounting of a differential-drive base.

    Attributes:
        wheel_radius_m: wheel radius [m].
        track_width_m: distance between the wheels' contact points [m].
        gear_ratio: motor turns per wheel turn [-].
        left_sign: +1 if a positive motor velocity drives the left wheel forward, else -1.
        right_sign: the same for the right motor.
        max_motor_turns_s: wheel-speed limit, as motor speed [turn/s]; always enforced.
    """

    wheel_radius_m: float = 0.08
    track_width_m: float = 0.45
    gear_ratio: float = 1.0
    left_sign: int = 1
    right_sign: int = -1
    max_motor_turns_s: float = 8.0

    def __post_init__(self) -> None:
        for name in ("wheel_radius_m", "track_width_m", "gear_ratio", "max_motor_turns_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive finite number, got {value}")
        for name in ("left_sign", "right_sign"):
            if getattr(self, name) not in (-1, 1):
                raise ValueError(f"{name} must be +1 or -1, got {getattr(self, name)}")

    @property
    def max_wheel_speed_mps(self) -> float:
        """Ground speed of a wheel at the motor speed limit [m/s]."""
        return self.max_motor_turns_s / self.gear_ratio * TURN_RAD * self.wheel_radius_m


@dataclass(frozen=True)
class WheelSpeeds:
    """Wheel angular speeds [rad/s], positive = driving the robot forward."""

    left_radps: float
    right_radps: float


@dataclass(frozen=True)
class MotorSpeeds:
    """Motor velocities as sent to the drives [turn/s], sign-corrected per side."""

    left_turns_s: float
    right_turns_s: float


def twist_to_wheels(command: Command, geom: DiffDriveGeometry) -> WheelSpeeds:
    """Wheel speeds that realise ``command`` (no limits applied)."""
    half = 0.5 * geom.track_width_m * command.omega_radps
    return WheelSpeeds(
        left_radps=(command.v_mps - half) / geom.wheel_radius_m,
        right_radps=(command.v_mps + half) / geom.wheel_radius_m,
    )


def wheels_to_twist(wheels: WheelSpeeds, geom: DiffDriveGeometry) -> Command:
    """The twist produced by ``wheels``."""
    r = geom.wheel_radius_m
    return Command(
        v_mps=0.5 * r * (wheels.right_radps + wheels.left_radps),
        omega_radps=r * (wheels.right_radps - wheels.left_radps) / geom.track_width_m,
    )


def wheels_to_motors(wheels: WheelSpeeds, geom: DiffDriveGeometry) -> MotorSpeeds:
    """Motor velocities [turn/s] for wheel speeds [rad/s]."""
    k = geom.gear_ratio / TURN_RAD
    return MotorSpeeds(
        left_turns_s=geom.left_sign * k * wheels.left_radps,
        right_turns_s=geom.right_sign * k * wheels.right_radps,
    )


def motors_to_wheels(motors: MotorSpeeds, geom: DiffDriveGeometry) -> WheelSpeeds:
    """Wheel speeds [rad/s] for motor velocities [turn/s]."""
    k = TURN_RAD / geom.gear_ratio
    return WheelSpeeds(
        left_radps=geom.left_sign * k * motors.left_turns_s,
        right_radps=geom.right_sign * k * motors.right_turns_s,
    )


def saturate(motors: MotorSpeeds, limit_turns_s: float) -> MotorSpeeds:
    """Scale both motors by one factor so neither exceeds ``limit_turns_s``.

    A common factor keeps the ratio of the wheel speeds, hence the curvature
    of the commanded path; non-finite inputs become a stop.
    """
    left, right = motors.left_turns_s, motors.right_turns_s
    if not (math.isfinite(left) and math.isfinite(right)):
        return MotorSpeeds(0.0, 0.0)
    peak = max(abs(left), abs(right))
    if peak <= limit_turns_s:
        return motors
    scale = limit_turns_s / peak
    return MotorSpeeds(left * scale, right * scale)


def command_to_motors(command: Command, geom: DiffDriveGeometry) -> MotorSpeeds:
    """Motor velocities for a twist, saturated at the geometry's wheel-speed limit."""
    raw = wheels_to_motors(twist_to_wheels(command, geom), geom)
    return saturate(raw, geom.max_motor_turns_s)


class Odometry:
    """Dead reckoning from the motors' position estimates.

    Feed it the two motor positions [turn] as the drives report them; it keeps
    the pose in its own start frame, which ``pose_in`` maps into the world.
    """

    def __init__(self, geom: DiffDriveGeometry) -> None:
        self._geom = geom
        self._last: tuple[float, float] | None = None
        self.x_m = 0.0
        self.y_m = 0.0
        self.theta_rad = 0.0

    def reset(self) -> None:
        """Forget the last reading and return to the origin of the start frame."""
        self._last = None
        self.x_m = self.y_m = self.theta_rad = 0.0

    def update(self, left_turns: float, right_turns: float) -> None:
        """Integrate the wheel travel since the previous reading (the first one only anchors)."""
        if not (math.isfinite(left_turns) and math.isfinite(right_turns)):
            return
        if self._last is None:
            self._last = (left_turns, right_turns)
            return
        d_left, d_right = left_turns - self._last[0], right_turns - self._last[1]
        self._last = (left_turns, right_turns)
        wheels = motors_to_wheels(MotorSpeeds(d_left, d_right), self._geom)  # [rad] travelled
        step = wheels_to_twist(wheels, self._geom)  # [m] and [rad] travelled
        ds, dtheta = step.v_mps, step.omega_radps
        if abs(dtheta) < 1e-9:
            heading = self.theta_rad + 0.5 * dtheta
            self.x_m += ds * math.cos(heading)
            self.y_m += ds * math.sin(heading)
        else:
            radius = ds / dtheta
            self.x_m += radius * (math.sin(self.theta_rad + dtheta) - math.sin(self.theta_rad))
            self.y_m -= radius * (math.cos(self.theta_rad + dtheta) - math.cos(self.theta_rad))
        self.theta_rad = math.atan2(
            math.sin(self.theta_rad + dtheta), math.cos(self.theta_rad + dtheta)
        )

    def pose_in(self, start: RobotState, velocity: Command) -> RobotState:
        """The pose in the frame where the odometry started at ``start``, with ``velocity``."""
        c, s = math.cos(start.theta_rad), math.sin(start.theta_rad)
        theta = start.theta_rad + self.theta_rad
        return RobotState(
            x_m=start.x_m + c * self.x_m - s * self.y_m,
            y_m=start.y_m + s * self.x_m + c * self.y_m,
            theta_rad=math.atan2(math.sin(theta), math.cos(theta)),
            v_mps=velocity.v_mps,
            omega_radps=velocity.omega_radps,
        )
