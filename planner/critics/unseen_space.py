"""Unseen-space critic (frontier-only): the paper's ``c3 rho``, the risk from humans the robot cannot see.

Sharma & How (§IV): ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)`` over the
hypothetical humans Psi that enter the seen region from the frontier (sampled
by the planner into the tick context). The loss of a candidate against one of
them is ``max_t (v(t) / v_max)^2 exp(-t / tau) k(d)`` (``planner.risk.unseen_risk``):
it grows with the robot's speed at the conflict, so a slow peek is cheap and a
blind fast pass is expensive; the time discount ``tau`` is a documented
departure ("Time discount in the unseen-human loss" in docs/PLANNER.md).
This is the ``nopeek`` arm's term: fear of unseen space without credit for
looking (``planner.critics.visibility_rho`` is ``peek``'s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, TickContext
from planner.risk import unseen_risk


@dataclass(frozen=True)
class UnseenSpaceRisk:
    """The unseen-human risk of every candidate (0 for those that hit a wall).

    Attributes:
        rho: ``(N,)`` ``max(0, cvar - eps_peek)``.
        cvar: ``(N,)`` ``CVaR_alpha_peek`` of the loss over Psi.
    """

    rho: np.ndarray
    cvar: np.ndarray


def unseen_space_risk(ctx: TickContext) -> UnseenSpaceRisk:
    """rho and its CVaR for one tick; call through ``ctx.shared``."""
    params = ctx.params
    rho_f, risk_f = unseen_risk(
        ctx.free_xy,
        ctx.free_speed_mps,
        ctx.psi_W,
        ctx.robot_radius_m + params.human_radius_m,
        params.psi_band_m,
        float(ctx.v_max_mps),
        params.psi_time_constant_s,
        params.dt_s,
        params.alpha_peek,
        params.eps_peek,
        prefix=ctx.prefix,
    )
    return UnseenSpaceRisk(rho=ctx.scatter(rho_f), cvar=ctx.scatter(risk_f))


class UnseenSpaceCritic(Critic):
    """``c3 * rho``."""

    name = "rho"
    weight = "c3"
    params = ("c3", "alpha_peek", "eps_peek", "psi_band_m", "psi_time_constant_s", "human_radius_m")
    uses_frontier_psi = True

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.params.c3 * ctx.shared(unseen_space_risk).rho

    def extras(self, ctx: TickContext, best: int) -> dict[str, float]:
        unseen = ctx.shared(unseen_space_risk)
        return {"rho": float(unseen.rho[best]), "cvar_peek": float(unseen.cvar[best])}
