"""The peek-and-pass cost, one critic per term (Nav2 MPPI's critics, Sharma & How §IV's J).

``CRITICS`` lists them in summation order; ``PeekPassPlanner`` sums their
scores and keeps each one's value per candidate under the critic's name. To
add a term: write a module here with a ``Critic`` subclass (name, weight,
params, ``score``), add its parameters to ``planner.config.PlannerParams``,
and add one line below. docs/PLANNER.md maps each critic to the paper.
"""

from __future__ import annotations

from planner.critics.base import Critic, TickContext
from planner.critics.contact import ContactCritic
from planner.critics.goal import GoalCritic
from planner.critics.heading import HeadingCritic
from planner.critics.observed_humans import ObservedHumanCritic
from planner.critics.static_obstacles import StaticObstacleCritic
from planner.critics.unseen_space import UnseenSpaceCritic

#: Every critic of the peek planner, in summation order.
CRITICS: tuple[Critic, ...] = (
    GoalCritic(),
    HeadingCritic(),
    StaticObstacleCritic(),
    ObservedHumanCritic(),
    ContactCritic(),
    UnseenSpaceCritic(),
)

__all__ = ["CRITICS", "Critic", "TickContext"]
