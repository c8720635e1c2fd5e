"""The visibility-aware rho's own parameters: a typed view of the ``PlannerParams`` fields it reads.

The fields stay flat in ``planner.config.PlannerParams`` (the names the dashboard
PATCHes, the CLI and the tests use); the critic and its math read this view, built
once per tick (``rho_params``), so what the term depends on is one type.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.critics.base import CriticParams, TickContext
from planner.footprint import Footprint


@dataclass(frozen=True)
class RhoParams(CriticParams):
    """What ``c3 rho`` reads (SI units; the meaning of each is ``PlannerParams``').

    Attributes:
        c3: weight of the term.
        alpha_peek: CVaR level over Psi.
        eps_peek: tolerated CVaR (rho is what exceeds it).
        psi_band_m: soft band beyond contact [m].
        human_radius_m: body radius of a hypothetical human [m].
        reaction_time_s: time from seeing a human to braking [s].
        reveal_check_steps: reveal checks every this many steps (1: every step).
        a_brake_mps2: braking deceleration [m/s^2].
        dt_s: step [s].
        footprint_lidar_range_m: modelled lidar range [m].
        footprint_camera_range_m: modelled camera range [m].
        footprint_camera_half_fov_rad: modelled camera half field of view [rad].
        psi_samples: hypothetical humans drawn in unseen free space.
        human_top_speed_mps: their top speed [m/s].
        psi_min_speed_fraction: their slowest speed, as a fraction of the top speed.
        psi_spread_rad: spread of their headings [rad].
        psi_toward_eye_fraction: share of them heading for the robot.
        horizon_steps: steps of their rollouts (``PlannerParams.horizon_steps``, derived).
    """

    c3: float
    alpha_peek: float
    eps_peek: float
    psi_band_m: float
    human_radius_m: float
    reaction_time_s: float
    reveal_check_steps: int
    a_brake_mps2: float
    dt_s: float
    footprint_lidar_range_m: float
    footprint_camera_range_m: float
    footprint_camera_half_fov_rad: float
    psi_samples: int
    human_top_speed_mps: float
    psi_min_speed_fraction: float
    psi_spread_rad: float
    psi_toward_eye_fraction: float
    horizon_steps: int

    @property
    def footprint(self) -> Footprint:
        """The modelled sensors."""
        return Footprint(self.footprint_lidar_range_m, self.footprint_camera_range_m,
                         self.footprint_camera_half_fov_rad)


def rho_params(ctx: TickContext) -> RhoParams:
    """The view of the tick's parameters; call through ``ctx.shared``."""
    return RhoParams.of(ctx.params)
