"""The peek-and-pass cost, one critic per term (Nav2 MPPI's critics, Sharma & How §IV's J).

``CRITICS`` lists them in summation order; ``PeekPassPlanner`` sums their
scores and keeps each one's value per candidate under the critic's name. To
add a term: write a module here with a ``Critic`` subclass (name, weight,
params, ``score``), add its parameters to ``planner.config.PlannerParams``,
and add one line below. docs/PLANNER.md maps each critic to the paper.
``CRITICS`` is the ``peek`` arm's set, with the visibility-aware rho (credit
for what a candidate's own sensors would reveal); ``NOPEEK_CRITICS`` puts the
frontier-only rho in its place (fear of unseen space, no credit for looking),
for the ``nopeek`` arm, the ``blind`` arm (c3 = 0, so the cheaper term) and the
``peek-frontier`` reference (the peek planner before the visibility-aware rho).
"""

from __future__ import annotations

from planner.critics.base import Critic, TickContext
from planner.critics.contact import ContactCritic
from planner.critics.failsafe_speed import FailsafeSpeedCritic
from planner.critics.goal import GoalCritic
from planner.critics.heading import HeadingCritic
from planner.critics.observed_humans import ObservedHumanCritic
from planner.critics.static_obstacles import StaticObstacleCritic
from planner.critics.unseen_space import UnseenSpaceCritic
from planner.critics.visibility_rho import VisibilityRhoCritic

_SHARED: tuple[Critic, ...] = (
    GoalCritic(),
    HeadingCritic(),
    StaticObstacleCritic(),
    ObservedHumanCritic(),
    ContactCritic(),
    FailsafeSpeedCritic(),
)

#: Every critic of the peek planner, in summation order: rho credits what a candidate reveals.
CRITICS: tuple[Critic, ...] = _SHARED + (VisibilityRhoCritic(),)

#: The frontier-only rho in its place (fear of unseen space, no credit for looking): ``nopeek``.
NOPEEK_CRITICS: tuple[Critic, ...] = _SHARED + (UnseenSpaceCritic(),)

__all__ = ["CRITICS", "NOPEEK_CRITICS", "Critic", "TickContext"]
