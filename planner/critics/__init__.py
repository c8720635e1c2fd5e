"""The peek-and-pass cost, one critic per term (Nav2 MPPI's critics, Sharma & How §IV's J).

``CRITICS`` lists them in summation order; ``PeekPassPlanner`` sums their
scores and keeps each one's value per candidate under the critic's name. To
add a term: write a module here with a ``Critic`` subclass (name, weight,
params, ``score``), add its parameters to ``planner.config.PlannerParams``,
and add one line below. docs/PLANNER.md maps each critic to the paper.
``CRITICS`` (frontier-only rho) is still the ``peek`` and ``nopeek`` arms'
set; ``VISIBILITY_CRITICS`` puts the visibility-aware rho (credit for what a
candidate's own sensors would reveal) in its place, for the ``peek-vis`` arm.
It is not yet ``peek``'s default: with it the robot peeks where the R5
behaviour tests expect it to follow (demo-pass-slowing), and its tick is over
the 20 ms p95 budget on this machine (docs/PLANNER.md, "Visibility-aware rho").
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
    UnseenSpaceCritic(),
)

#: The nopeek arm's critics: the frontier-only rho (fear of unseen space, no credit for looking).
NOPEEK_CRITICS: tuple[Critic, ...] = CRITICS

#: The same with the visibility-aware rho in place of the frontier-only one (the ``peek-vis`` arm).
VISIBILITY_CRITICS: tuple[Critic, ...] = CRITICS[:-1] + (VisibilityRhoCritic(),)

__all__ = ["CRITICS", "NOPEEK_CRITICS", "VISIBILITY_CRITICS", "Critic", "TickContext"]
