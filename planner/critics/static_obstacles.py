"""Static-obstacle critic: the paper's ``c2 p_coll^0``.

Sharma & How (§IV) sum the chance of hitting a static obstacle, read from the
costmap along the trajectory, into ``p_coll``. ``p_coll^0`` is the worst
costmap value along each rollout (``planner.mapping.static_collision_prob``);
the planner reads it while building the tick context, because a rollout that
reaches 1 hits a wall and is infeasible whatever the other terms say.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, CriticParams, TickContext


@dataclass(frozen=True)
class StaticParams(CriticParams):
    """What ``c2 p_coll^0`` reads.

    Attributes:
        c2: weight of the term (shared with the observed humans' term).
    """

    c2: float


class StaticObstacleCritic(Critic):
    """``c2 * p_coll^0``."""

    name = "static"
    weight = "c2"
    params = ("c2",)
    view = StaticParams

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(StaticParams.of_tick).c2 * ctx.p_static
