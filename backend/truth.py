"""Simulator ground truth for display: every human, seen by the robot's sensors or not.

A backend with a simulated world returns a ``GroundTruth`` from ``truth()``;
hardware alone returns None. The planner never reads it: it sees only what
the sensors report in the ``Observation``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GroundTruth:
    """Where the simulated humans are, in the hallway frame ``W``.

    Attributes:
        humans_W: ``(N, 2)`` [m] positions.
        radii_m: ``(N,)`` [m] body radii, rows as ``humans_W``.
        velocities_W: ``(N, 2)`` [m/s] velocities, rows as ``humans_W``.

    Raises:
        ValueError: the arrays disagree in shape.
    """

    humans_W: np.ndarray
    radii_m: np.ndarray
    velocities_W: np.ndarray

    def __post_init__(self) -> None:
        humans = np.asarray(self.humans_W, dtype=float).reshape(-1, 2)
        radii = np.asarray(self.radii_m, dtype=float).reshape(-1)
        velocities = np.asarray(self.velocities_W, dtype=float).reshape(-1, 2)
        if not len(humans) == len(radii) == len(velocities):
            raise ValueError(
                f"ground truth rows disagree: {len(humans)} humans, {len(radii)} radii, "
                f"{len(velocities)} velocities"
            )
        object.__setattr__(self, "humans_W", humans)
        object.__setattr__(self, "radii_m", radii)
        object.__setattr__(self, "velocities_W", velocities)
