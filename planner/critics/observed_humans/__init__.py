"""The observed humans' term, ``c2 sum_i p_coll^i``: the critic, its parameters, its math.

- ``critic``: ``ObservedHumanCritic`` and the tick's shared ``observed_human_risk``
  (p_coll and the contact CVaR, which ``planner.critics.contact`` weighs);
- ``params``: ``HumanParams``, the typed view of the ``PlannerParams`` fields it reads;
- ``risk``: the pair losses and their CVaR (numpy reference; the compiled loop is
  ``planner.fast.critics.observed_humans.risk``).
"""

from __future__ import annotations

from planner.critics.observed_humans.critic import (
    ObservedHumanCritic,
    ObservedHumanRisk,
    observed_human_risk,
)
from planner.critics.observed_humans.params import HumanParams
from planner.critics.observed_humans.risk import human_risk_terms

__all__ = [
    "HumanParams", "ObservedHumanCritic", "ObservedHumanRisk", "human_risk_terms", "observed_human_risk",
]
