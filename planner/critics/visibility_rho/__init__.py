"""The visibility-aware rho, ``c3 rho`` with credit for looking: the critic, its parameters, its math.

- ``critic``: ``VisibilityRhoCritic`` and the per-tick pieces it shares (Psi, footprint,
  occluders, the risk of every candidate);
- ``params``: ``RhoParams``, the typed view of the ``PlannerParams`` fields it reads;
- ``reveal``: the reveal-aware loss and its CVaR (numpy references; the compiled loops
  are ``planner.fast.critics.visibility_rho.reveal``).
"""

from __future__ import annotations

from planner.critics.visibility_rho.critic import (
    PSI_STREAM,
    VisibilityRhoCritic,
    footprint_of,
    occluders_of,
    unseen_psi,
    visibility_rho,
)
from planner.critics.visibility_rho.params import RhoParams, rho_params
from planner.critics.visibility_rho.reveal import Occluders, RevealRisk, reveal_aware_risk

__all__ = [
    "PSI_STREAM", "Occluders", "RevealRisk", "RhoParams", "VisibilityRhoCritic", "footprint_of",
    "occluders_of", "reveal_aware_risk", "rho_params", "unseen_psi", "visibility_rho",
]
