"""Contact critic: ``c_contact`` times the chance of body contact with a tracked human.

Not a separate term in Sharma & How's J, where contact is part of ``p_coll^i``
(a documented departure, "Contact term" in docs/PLANNER.md): the fraction of a
human's samples that touch the robot (a CVaR at ``alpha_contact``; 1 gives the
plain fraction) is weighed again, heavily, so that progress towards the goal
never pays for a likely collision. It is computed with the observed-human
term, in one pass over the pairwise distances.
"""

from __future__ import annotations

import numpy as np

from planner.critics.base import Critic, TickContext
from planner.critics.observed_humans import observed_human_risk


class ContactCritic(Critic):
    """``c_contact * sum_i CVaR_alpha_contact(contact with human i)``."""

    name = "contact"
    weight = "c_contact"
    params = ("c_contact", "alpha_contact")

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.params.c_contact * ctx.shared(observed_human_risk).p_contact
