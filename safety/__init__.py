"""The safety governor: the last word between planner/teleop and every robot backend.

A top-level package below ``experiments`` in the import layers, so that headless episodes
(``experiments.episode.run_episode``, sweeps, tune, golden) run the same governor as ``serve``
(``app.runtime.loop``). ``safety.governor`` arbitrates and limits commands; ``safety.law`` is its
fail-safe against people from unseen space (the planner's ``planner.failsafe`` test).
"""

from __future__ import annotations

from safety.governor import (
    HOLDING_SOURCES,
    Decision,
    Held,
    Mode,
    SafetyGovernor,
    SafetyLimits,
    Source,
    held_by,
    separation_bound,
)
from safety.law import FailsafeGate, GateOutcome, admitted, hidden_speed_bound, warm_up

__all__ = [
    "HOLDING_SOURCES",
    "Decision",
    "FailsafeGate",
    "GateOutcome",
    "Held",
    "Mode",
    "SafetyGovernor",
    "SafetyLimits",
    "Source",
    "admitted",
    "held_by",
    "hidden_speed_bound",
    "separation_bound",
    "warm_up",
]
