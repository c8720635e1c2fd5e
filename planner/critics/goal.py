"""Goal critic: progress towards the (local) goal, the paper's ``c1 ||x(t_f) - x_g||^2``.

Sharma & How (§IV) weigh the terminal squared distance to the goal. Here it is
the mean over the horizon of ``goal_linear_gain_m`` times the distance (or of
the squared distance when the gain is None), to the goal pulled to at most
``local_goal_m`` from the robot: see "Goal term" in docs/PLANNER.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, CriticParams, TickContext
from planner.fast import base as kernels
from planner.fast.critics import goal as fast


def goal_cost(xy: np.ndarray, goal_W: np.ndarray, linear_gain_m: float | None) -> np.ndarray:
    """``(N,)`` mean over the horizon of the squared distance to the goal, or of
    ``linear_gain_m`` times the distance.

    Args:
        xy: ``(N, T, 2)`` rollout positions [m].
        goal_W: ``(2,)`` the (local) goal [m].
        linear_gain_m: None for the squared distance.
    """
    if kernels.compiled() and xy.shape[1] <= fast.GOAL_MAX_STEPS:
        return fast.goal_cost(np.asarray(xy, dtype=float), goal_W, linear_gain_m)  # strided views read in place
    squared = ((xy - goal_W) ** 2).sum(axis=-1)
    if linear_gain_m is None:
        return np.asarray(squared.mean(axis=1), dtype=float)
    return np.asarray(linear_gain_m * np.sqrt(squared).mean(axis=1), dtype=float)


@dataclass(frozen=True)
class GoalParams(CriticParams):
    """What ``c1 goal_cost`` reads (the meaning of each is ``PlannerParams``').

    Attributes:
        c1: weight of the term.
        goal_linear_gain_m: None for the squared distance, else the gain of the distance [m].
    """

    c1: float
    goal_linear_gain_m: float | None


class GoalCritic(Critic):
    """``c1 * goal_cost`` towards the local goal."""

    name = "goal"
    weight = "c1"
    params = ("c1", "goal_linear_gain_m")
    view = GoalParams

    def score(self, ctx: TickContext) -> np.ndarray:
        p = ctx.shared(GoalParams.of_tick)
        return p.c1 * goal_cost(ctx.xy, ctx.local_goal_W, p.goal_linear_gain_m)
