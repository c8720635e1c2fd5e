"""Shared fixtures for simulator tests."""

from __future__ import annotations

import pytest

from sim.scenarios import HumanSpec


@pytest.fixture
def walker() -> HumanSpec:
    """A human walking +x at 1 m/s in the right-hand lane, 3 m ahead of the default robot start."""
    return HumanSpec(x_m=5.0, y_m=-0.75, direction=1, speed_mps=1.0, lane_y_m=-0.75, role="lead")
