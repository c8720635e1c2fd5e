"""Static-obstacle critic: the paper's ``c2 p_coll^0``.

Sharma & How (§IV) sum the chance of hitting a static obstacle, read from the
costmap along the trajectory, into ``p_coll``. ``p_coll^0`` is the worst
costmap value along each rollout (``planner.mapping.static_collision_prob``);
the planner reads it while building the tick context, because a rollout that
reaches 1 hits a wall and is infeasible whatever the other terms say.
"""

from __future__ import annotations

import numpy as np

from planner.critics.base import Critic, TickContext


class StaticObstacleCritic(Critic):
    """``c2 * p_coll^0``."""

    name = "static"
    weight = "c2"
    params = ("c2",)

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.params.c2 * ctx.p_static
