"""Contact critic: ``c_contact`` times the chance of body contact with a tracked human.

Not a separate term in Sharma & How's J, where contact is part of ``p_coll^i``
(a documented departure, "Contact term" in docs/PLANNER.md): the fraction of a
human's samples that touch the robot (a CVaR at ``alpha_contact``; 1 gives the
plain fraction) is weighed again, heavily, so that progress towards the goal
never pays for a likely collision. It is computed with the observed-human
term, in one pass over the pairwise distances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, CriticParams, TickContext
from planner.critics.observed_humans import observed_human_risk


@dataclass(frozen=True)
class ContactParams(CriticParams):
    """What ``c_contact`` times the contact CVaR reads.

    Attributes:
        c_contact: weight of the term.
        alpha_contact: CVaR level of the contact-only term (computed with the observed humans' risk).
    """

    c_contact: float
    alpha_contact: float


class ContactCritic(Critic):
    """``c_contact * sum_i CVaR_alpha_contact(contact with human i)``."""

    name = "contact"
    weight = "c_contact"
    params = ("c_contact", "alpha_contact")
    view = ContactParams

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(ContactParams.of_tick).c_contact * ctx.shared(observed_human_risk).p_contact
