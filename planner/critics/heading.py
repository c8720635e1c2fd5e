"""Heading critic: ``c_heading max(0, -cos(heading error))`` at the end of the horizon.

Not in Sharma & How's J (a documented departure, "Heading term" in
docs/PLANNER.md): zero unless a candidate ends facing more than 90 degrees away
from the goal. Without it a robot that an evasive turn left facing away from
the goal sees no gain in turning back (turning in place does not shorten any
distance within 3 s) and stays stopped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, CriticParams, TickContext
from planner.primitives import THETA


def heading_error_cost(final: np.ndarray, goal_W: np.ndarray) -> np.ndarray:
    """How much each final heading faces away from the goal: ``max(0, -cos(error))``,
    0 while the goal is less than 90 degrees off; faded out from 3 m to 1 m before
    the goal, where arriving matters and the bearing means little.

    Args:
        final: ``(N, 5)`` final rollout rows.
        goal_W: ``(2,)`` [m].
    """
    to_goal = goal_W[None, :] - final[:, :2]
    dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
    bearing = np.arctan2(to_goal[:, 1], to_goal[:, 0])
    fade = np.clip((dist - 1.0) / 2.0, 0.0, 1.0)
    return np.asarray(np.maximum(0.0, -np.cos(final[:, THETA] - bearing)) * fade, dtype=float)


@dataclass(frozen=True)
class HeadingParams(CriticParams):
    """What ``c_heading heading_error_cost`` reads.

    Attributes:
        c_heading: weight of the term.
    """

    c_heading: float


class HeadingCritic(Critic):
    """``c_heading * heading_error_cost`` of the final rollout row."""

    name = "heading"
    weight = "c_heading"
    params = ("c_heading",)
    view = HeadingParams

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(HeadingParams.of_tick).c_heading * heading_error_cost(ctx.states[:, -1], ctx.local_goal_W)
