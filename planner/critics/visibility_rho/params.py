"""The visibility-aware rho's own parameters: a typed view of the ``PlannerParams`` fields it reads.

The fields stay flat in ``planner.config.PlannerParams`` (the names the dashboard
PATCHes, the CLI and the tests use); the critic and its math read this view, built
once per tick (``rho_params``), so what the term depends on is one type.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from planner.config import PlannerParams
from planner.critics.base import TickContext
from planner.footprint import Footprint


@dataclass(frozen=True)
class RhoParams:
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

    @staticmethod
    def of(p: PlannerParams) -> RhoParams:
        """The view of ``p``."""
        return RhoParams(
            c3=p.c3,
            alpha_peek=p.alpha_peek,
            eps_peek=p.eps_peek,
            psi_band_m=p.psi_band_m,
            human_radius_m=p.human_radius_m,
            reaction_time_s=p.reaction_time_s,
            reveal_check_steps=p.reveal_check_steps,
            a_brake_mps2=p.a_brake_mps2,
            dt_s=p.dt_s,
            footprint_lidar_range_m=p.footprint_lidar_range_m,
            footprint_camera_range_m=p.footprint_camera_range_m,
            footprint_camera_half_fov_rad=p.footprint_camera_half_fov_rad,
            psi_samples=p.psi_samples,
            human_top_speed_mps=p.human_top_speed_mps,
            psi_min_speed_fraction=p.psi_min_speed_fraction,
            psi_spread_rad=p.psi_spread_rad,
            psi_toward_eye_fraction=p.psi_toward_eye_fraction,
            horizon_steps=p.horizon_steps,
        )

    @staticmethod
    def names() -> tuple[str, ...]:
        """The names of the view, in its order (``PlannerParams`` fields, and the derived ``horizon_steps``)."""
        return tuple(f.name for f in fields(RhoParams))

    @property
    def footprint(self) -> Footprint:
        """The modelled sensors."""
        return Footprint(self.footprint_lidar_range_m, self.footprint_camera_range_m,
                         self.footprint_camera_half_fov_rad)


def rho_params(ctx: TickContext) -> RhoParams:
    """The view of the tick's parameters; call through ``ctx.shared``."""
    return RhoParams.of(ctx.params)
