"""The visibility-aware unseen-space critic: ``c3 rho`` that credits a candidate for what it reveals.

Sharma & How (§IV): ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)``. Here Psi
are hypothetical humans in unseen free space walking into the seen region
(``planner.risk.sample_unseen_humans``), and one of them costs a candidate only
for the part driven before the candidate's own sensor footprint would have
revealed it early enough to stop (``planner.critics.visibility_rho.reveal``). It reads
its own parameters through ``RhoParams`` (``planner.critics.visibility_rho.params``). The derivation and
a figure of one tick are in docs/PLANNER.md, "Visibility-aware rho". This is
the ``peek`` arm's term; ``nopeek`` keeps the frontier-only one
(``planner.critics.unseen_space``).
"""

from __future__ import annotations

import numpy as np

from planner.critics.base import Critic, TickContext
from planner.critics.visibility_rho.params import RhoParams, rho_params
from planner.critics.visibility_rho.reveal import Occluders, RevealRisk, reveal_aware_risk
from planner.footprint import Footprint
from planner.primitives import THETA
from planner.risk import sample_unseen_humans

#: Stream of the tick's seed the hidden Psi are drawn from (the frontier Psi use 1).
PSI_STREAM = 2


def unseen_psi(ctx: TickContext) -> np.ndarray:
    """``(P, T, 2)`` [m] hypothetical humans in unseen free space; call through ``ctx.shared``."""
    params = ctx.shared(rho_params)
    _, path = sample_unseen_humans(
        ctx.local,
        ctx.states[0, 0, :2],
        params.psi_samples,
        params.human_top_speed_mps,
        params.psi_min_speed_fraction,
        params.psi_spread_rad,
        params.horizon_steps,
        params.dt_s,
        np.random.default_rng([ctx.seed, PSI_STREAM]),
        toward_eye_fraction=params.psi_toward_eye_fraction,
        compiled_transform=ctx.guard_approximations,
    )
    return path


def footprint_of(ctx: TickContext) -> Footprint:
    """The modelled sensors of the tick's parameters."""
    return ctx.shared(rho_params).footprint


def occluders_of(ctx: TickContext) -> Occluders:
    """Seen humans along their mean predicted paths, and the walls near the candidates."""
    h = ctx.samples_W.shape[0]
    radii = np.array([t.radius_m for t in ctx.tracks], dtype=float) if h else np.zeros(0)
    return Occluders(ctx.mean_path_W, radii, ctx.walls)


def visibility_rho(ctx: TickContext) -> RevealRisk:
    """The visibility-aware rho of every candidate; call through ``ctx.shared``."""
    free = ctx.free
    risk = reveal_aware_risk(
        ctx.free_xy,
        ctx.states[free, 1:, THETA],
        ctx.free_speed_mps,
        ctx.shared(unseen_psi),
        occluders_of(ctx),
        ctx.robot_radius_m,
        float(ctx.v_max_mps),
        ctx.shared(rho_params),
        prefix=ctx.prefix,
        compiled_pairs=ctx.guard_approximations,
    )
    loss = np.zeros((ctx.size, risk.loss.shape[1]))
    loss[free] = risk.loss
    return RevealRisk(
        rho=ctx.scatter(risk.rho),
        cvar=ctx.scatter(risk.cvar),
        loss=loss,
        pair_candidate=free[risk.pair_candidate],
        pair_psi=risk.pair_psi,
        pair_reveal_step=risk.pair_reveal_step,
    )


class VisibilityRhoCritic(Critic):
    """``c3 * rho`` with credit for looking."""

    name = "rho"
    weight = "c3"
    params = (
        "c3",
        "alpha_peek",
        "eps_peek",
        "psi_band_m",
        "human_radius_m",
        "psi_toward_eye_fraction",
        "reaction_time_s",
        "reveal_check_steps",
        "footprint_lidar_range_m",
        "footprint_camera_range_m",
        "footprint_camera_half_fov_rad",
    )
    view = RhoParams

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(rho_params).c3 * ctx.shared(visibility_rho).rho

    def extras(self, ctx: TickContext, best: int) -> dict[str, float]:
        risk = ctx.shared(visibility_rho)
        return {"rho": float(risk.rho[best]), "cvar_peek": float(risk.cvar[best])}

    def psi_W(self, ctx: TickContext) -> np.ndarray | None:
        return ctx.shared(unseen_psi)
