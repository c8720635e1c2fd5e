"""The peek-and-pass cost, one critic per term (Nav2 MPPI's critics, Sharma & How §IV's J).

``CRITICS`` lists them in summation order; ``PeekPassPlanner`` sums their
scores and keeps each one's value per candidate under the critic's name. To
add a term: write a module here with a ``Critic`` subclass (name, weight,
params, ``score``), add its parameters to ``planner.config.PlannerParams``,
and add one line below. docs/PLANNER.md maps each critic to the paper.
``NOPEEK_CRITICS`` is the ``nopeek`` arm's set: the frontier-only rho in
place of the visibility-aware one.
"""

from __future__ import annotations

from planner.critics.base import Critic, TickContext
from planner.critics.contact import ContactCritic
from planner.critics.goal import GoalCritic
from planner.critics.heading import HeadingCritic
from planner.critics.observed_humans import ObservedHumanCritic
from planner.critics.static_obstacles import StaticObstacleCritic
from planner.critics.unseen_space import UnseenSpaceCritic
from planner.critics.visibility_rho import VisibilityRhoCritic

#: Every critic of the peek planner, in summation order.
CRITICS: tuple[Critic, ...] = (
    GoalCritic(),
    HeadingCritic(),
    StaticObstacleCritic(),
    ObservedHumanCritic(),
    ContactCritic(),
    VisibilityRhoCritic(),
)

#: The nopeek arm's critics: the same, with the frontier-only rho (fear of unseen space, no credit for looking).
NOPEEK_CRITICS: tuple[Critic, ...] = CRITICS[:-1] + (UnseenSpaceCritic(),)

__all__ = ["CRITICS", "NOPEEK_CRITICS", "Critic", "TickContext"]
