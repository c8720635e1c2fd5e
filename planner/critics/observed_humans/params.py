"""The observed humans' own parameters: a typed view of the ``PlannerParams`` fields their risk reads."""

from __future__ import annotations

from dataclasses import dataclass

from planner.critics.base import CriticParams


@dataclass(frozen=True)
class HumanParams(CriticParams):
    """What ``c2 sum_i p_coll^i`` and the contact CVaR computed with it read (``PlannerParams``' meanings).

    Attributes:
        c2: weight of the term.
        alpha_coll: CVaR level of p_coll^i over a human's samples.
        alpha_contact: CVaR level of the contact-only term (``planner.critics.contact`` weighs it).
        human_band_m: soft band beyond contact [m] (personal space).
        human_band_speed_floor: least weight of the band (1: the band always counts in full).
        human_band_speed_power: power of the robot's speed share in the band's weight.
        human_band_walking_mps: a human this fast weighs the band in full [m/s].
    """

    c2: float
    alpha_coll: float
    alpha_contact: float
    human_band_m: float
    human_band_speed_floor: float
    human_band_speed_power: float
    human_band_walking_mps: float
