"""The ``blind`` arm: the peek-and-pass planner with no fear of unseen space (c3 = 0).

Sharma & How ("Look Before You Leap", §IV) weigh the risk of humans hidden in
unseen space with c3 in ``J = c1 goal + c2 p_coll + c3 rho``. Three arms
measure what looking is worth (docs/DESIGN.md §2): ``peek`` (fear of unseen
space and credit for looking), ``nopeek`` (fear without credit) and this one,
which drops rho altogether, so it passes a slow walker as soon as the seen
humans allow, whatever the walker hides. Everything else (critics, search,
labels, parameters) is the ``peek`` planner's; its rho critic is the frontier one,
cheaper and multiplied by 0 all the same.
"""

from __future__ import annotations

from typing import Any

from planner.config import PlannerParams
from planner.critics import NOPEEK_CRITICS
from planner.peek_pass import PeekPassPlanner


def make_blind_planner(**overrides: Any) -> PeekPassPlanner:
    """The peek planner with c3 = 0; other keyword overrides go to ``PlannerParams``.

    Raises:
        ValueError: a c3 override other than 0 (that would not be the blind arm).
        pydantic.ValidationError: naming another bad field.
    """
    c3 = overrides.pop("c3", 0.0)
    if float(c3) != 0.0:
        raise ValueError(f"the blind planner has c3 = 0 by definition, got c3={c3!r} (use 'peek' or 'nopeek')")
    # With c3 = 0 either rho scores nothing; the frontier one is the cheaper to compute.
    return PeekPassPlanner(PlannerParams(c3=0.0, **overrides), name="blind", critics=NOPEEK_CRITICS)
