"""Observed-human critic: the paper's ``c2 sum_i p_coll^i`` over the tracked humans.

Sharma & How (§IV): ``p_coll^i`` is a CVaR (level ``alpha_coll``) over human
i's predicted samples of the candidate's loss against that sample, 1 at body
contact and decaying over ``human_band_m`` beyond it
(``planner.critics.observed_humans.risk``). One departure, "Human band weighed by
speed" in docs/PLANNER.md: the band (personal space, not contact) weighs the
faster of the robot's share ``(v / v_max)^power`` (at least the floor) and the
human's own ``|v_h| / human_band_walking_mps``, so the robot may creep past a
person who stands still.

The contact-only CVaR comes out of the same pass over the pairwise distances;
``planner.critics.contact`` weighs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, TickContext
from planner.critics.observed_humans.params import HumanParams
from planner.critics.observed_humans.risk import human_risk_terms


@dataclass(frozen=True)
class ObservedHumanRisk:
    """The tracked-human risk of every candidate (0 for those that hit a wall).

    Attributes:
        p_coll: ``(N,)`` ``sum_i p_coll^i``, contact or band.
        p_contact: ``(N,)`` sum over humans of the contact-only CVaR (``alpha_contact``).
    """

    p_coll: np.ndarray
    p_contact: np.ndarray


def observed_human_risk(ctx: TickContext) -> ObservedHumanRisk:
    """Both tracked-human sums of one tick; call through ``ctx.shared``."""
    params = ctx.shared(HumanParams.of_tick)
    contact = np.array([ctx.robot_radius_m + t.radius_m for t in ctx.tracks])
    floor = params.human_band_speed_floor
    band_weight = human_weight = None
    if floor < 1.0:
        # The band (personal space, not contact) counts in proportion to the faster
        # of the robot and the human: creeping past a standing walker is allowed.
        v_ref = max(float(ctx.v_max_mps), 1e-6)
        share = np.clip(ctx.free_speed_mps / v_ref, 0.0, 1.0) ** params.human_band_speed_power
        band_weight = np.maximum(floor, share)
        walking = params.human_band_walking_mps
        human_weight = np.array([min(1.0, float(np.hypot(*t.velocity_W)) / walking) for t in ctx.tracks])
    p_each, touch_each = human_risk_terms(
        ctx.free_xy,
        ctx.samples_W,
        contact,
        params.human_band_m,
        params.alpha_coll,
        prefix=ctx.prefix,
        band_weight=band_weight,
        human_weight=human_weight,
        alpha_contact=params.alpha_contact,
        compiled_pairs=ctx.guard_approximations,
    )
    return ObservedHumanRisk(p_coll=ctx.scatter(p_each.sum(axis=1)), p_contact=ctx.scatter(touch_each.sum(axis=1)))


class ObservedHumanCritic(Critic):
    """``c2 * sum_i p_coll^i``."""

    name = "human"
    weight = "c2"
    params = (
        "c2",
        "alpha_coll",
        "human_band_m",
        "human_band_speed_floor",
        "human_band_speed_power",
        "human_band_walking_mps",
    )
    view = HumanParams

    def score(self, ctx: TickContext) -> np.ndarray:
        return ctx.shared(HumanParams.of_tick).c2 * ctx.shared(observed_human_risk).p_coll
