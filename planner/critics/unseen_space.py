"""Unseen-space critic (frontier-only): the paper's ``c3 rho``, the risk from humans the robot cannot see.

Sharma & How (§IV): ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)`` over the
hypothetical humans Psi that enter the seen region from the frontier (sampled
by the planner into the tick context). The loss of a candidate against one of
them is ``max_t (v(t) / v_max)^2 exp(-t / tau) k(d)`` (``unseen_risk``, below):
it grows with the robot's speed at the conflict, so a slow peek is cheap and a
blind fast pass is expensive; the time discount ``tau`` is a documented
departure ("Time discount in the unseen-human loss" in docs/PLANNER.md).
This is the ``nopeek`` arm's term: fear of unseen space without credit for
looking (``planner.critics.visibility_rho`` is ``peek``'s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.closest_approach import pairwise_max_loss
from planner.critics.base import Critic, CriticParams, TickContext
from planner.primitives import SharedPrefix
from planner.risk import cvar


@dataclass(frozen=True)
class UnseenSpaceParams(CriticParams):
    """What the frontier-only ``c3 rho`` reads (``PlannerParams``' meanings).

    Attributes:
        c3: weight of the term.
        alpha_peek: CVaR level over Psi.
        eps_peek: tolerated CVaR (rho is what exceeds it).
        psi_band_m: soft band beyond contact [m].
        psi_time_constant_s: conflicts at time t weigh ``exp(-t / tau)`` [s].
        human_radius_m: body radius of a hypothetical human [m].
        dt_s: step [s].
    """

    c3: float
    alpha_peek: float
    eps_peek: float
    psi_band_m: float
    psi_time_constant_s: float
    human_radius_m: float
    dt_s: float


def unseen_risk(
    cand_xy: np.ndarray,
    cand_speed: np.ndarray,
    psi_W: np.ndarray,
    contact_m: float,
    band_m: float,
    v_ref_mps: float,
    time_constant_s: float,
    dt_s: float,
    alpha_peek: float,
    eps_peek: float,
    prefix: SharedPrefix | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """rho for every candidate, and the CVaR it came from.

    Args:
        cand_xy: ``(N, T, 2)`` [m] candidate positions at steps 1..T.
        cand_speed: ``(N, T)`` [m/s] candidate speeds at the same steps.
        psi_W: ``(P, T, 2)`` [m] hypothetical-human rollouts.
        contact_m: robot radius + hypothetical human radius [m].
        band_m: soft band beyond contact [m].
        v_ref_mps: speed at which a conflict costs its full loss (the robot's top speed).
        time_constant_s: conflicts at time t weigh ``exp(-t / tau)``.
        dt_s: step [s].
        alpha_peek, eps_peek: CVaR level and tolerance.
        prefix: candidates known to coincide over their first steps.

    Returns:
        ``(rho (N,), cvar (N,))``.
    """
    n, t_steps = cand_speed.shape
    if psi_W.shape[0] == 0:
        zeros = np.zeros(n)
        return zeros, zeros
    times = dt_s * np.arange(1, t_steps + 1)
    speed_factor = np.clip(cand_speed / max(v_ref_mps, 1e-6), 0.0, None) ** 2
    weight = speed_factor * np.exp(-times / time_constant_s)[None, :]
    loss = pairwise_max_loss(cand_xy, psi_W, contact_m, band_m, weight=weight, prefix=prefix)
    risk = cvar(loss, alpha_peek, axis=-1)
    return np.maximum(0.0, risk - eps_peek), risk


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
    params = ctx.shared(UnseenSpaceParams.of_tick)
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
    view = UnseenSpaceParams
    uses_frontier_psi = True

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(UnseenSpaceParams.of_tick).c3 * ctx.shared(unseen_space_risk).rho

    def extras(self, ctx: TickContext, best: int) -> dict[str, float]:
        unseen = ctx.shared(unseen_space_risk)
        return {"rho": float(unseen.rho[best]), "cvar_peek": float(unseen.cvar[best])}
