"""The unicycle robot: exact arcs, speed, acceleration and turn-rate limits, profiles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.state import Command, RobotState
from sim.robot import PROFILES, RobotProfile, SimRobot


def test_a_constant_twist_drives_an_exact_circle() -> None:
    robot = SimRobot(PROFILES["default"], RobotState(0.0, 0.0, 0.0, 1.0, 0.5))
    robot.set_command(Command(1.0, 0.5))
    steps = 400
    for _ in range(steps):
        robot.step(2 * np.pi / 0.5 / steps)
    s = robot.state
    assert np.hypot(s.x_m, s.y_m) < 1e-9
    assert abs(s.theta_rad) < 1e-9


@settings(max_examples=30, deadline=None)
@given(
    v=st.floats(-5.0, 10.0),
    w=st.floats(-10.0, 10.0),
    profile=st.sampled_from(sorted(PROFILES)),
)
def test_commands_are_tracked_within_the_profile_limits(v: float, w: float, profile: str) -> None:
    p = PROFILES[profile]
    robot = SimRobot(p, RobotState(0.0, 0.0, 0.0))
    robot.set_command(Command(v, w))
    prev = robot.state
    dt = 0.05
    for _ in range(60):
        robot.step(dt)
        s = robot.state
        assert p.v_min_mps - 1e-9 <= s.v_mps <= p.v_max_mps + 1e-9
        assert abs(s.omega_radps) <= p.omega_max_radps + 1e-9
        assert abs(s.v_mps - prev.v_mps) <= p.a_max_mps2 * dt + 1e-9
        assert abs(s.omega_radps - prev.omega_radps) <= p.alpha_max_radps2 * dt + 1e-9
        prev = s
    assert s.v_mps == pytest.approx(float(np.clip(v, p.v_min_mps, p.v_max_mps)))


def test_the_hardware_profile_tops_out_at_1_mps() -> None:
    assert PROFILES["hardware"].v_max_mps == 1.0
    assert PROFILES["default"].v_max_mps == 3.0
    with pytest.raises(ValueError, match="v_max_mps"):
        RobotProfile(v_max_mps=0.0)
