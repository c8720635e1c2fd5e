"""Planners by name, imported on demand (python-can's BACKENDS pattern).

Every entry maps a name to ``(module, factory)``; the factory takes keyword
overrides of its parameters and returns an object following
``planner.state.Planner``.
"""

from __future__ import annotations

import importlib
from typing import Any

from planner.state import Planner

PLANNERS: dict[str, tuple[str, str]] = {
    "follow": ("planner.follow", "FollowPlanner"),
    "peek": ("planner.peek_pass", "make_peek_planner"),
    "nopeek": ("planner.peek_pass", "make_nopeek_planner"),
    "blind": ("planner.blind", "make_blind_planner"),
    "peek-frontier": ("planner.peek_pass", "make_peek_frontier_planner"),
    "distilled": ("planner.distilled.planner", "make_distilled_planner"),
    "cadrl": ("planner.baselines.cadrl", "CadrlPlanner"),
    "psmm": ("planner.baselines.psmm", "PsmmPlanner"),
    "hateb": ("planner.baselines.hateb", "HatebPlanner"),
}


#: Planners whose ``predictor`` parameter chooses the human predictor (``PlannerParams``).
PREDICTING_PLANNERS: frozenset[str] = frozenset({"peek", "nopeek", "blind", "peek-frontier", "distilled"})


#: Planners that draw random samples (their parameters have a ``seed``): an episode seeds them with its own
#: seed (``make_episode_planner``), so two seeds of a scene without a random crowd are two episodes.
SEEDED_PLANNERS: frozenset[str] = PREDICTING_PLANNERS | {"cadrl"}


def uses_predictor(name: str) -> bool:
    """Whether the planner registered as ``name`` takes a ``predictor`` parameter."""
    return name in PREDICTING_PLANNERS


class UnknownPlannerError(ValueError):
    """No planner is registered under the requested name."""


def available_planners() -> list[str]:
    """Names whose module can be imported (others are listed but not built yet)."""
    names = []
    for name, (module_name, attr) in PLANNERS.items():
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        if hasattr(module, attr):
            names.append(name)
    return names


def make_planner(name: str, **overrides: Any) -> Planner:
    """Build the planner registered as ``name``; imports only that planner's module.

    Raises: UnknownPlannerError naming the valid planners.
    """
    entry = PLANNERS.get(name)
    factory = None
    if entry is not None:
        module_name, attr = entry
        try:
            factory = getattr(importlib.import_module(module_name), attr, None)
        except ImportError:
            factory = None
    if factory is None:
        raise UnknownPlannerError(
            f"unknown planner {name!r}; valid planners: {', '.join(available_planners())}"
        )
    planner: Planner = factory(**overrides)
    return planner


def make_episode_planner(name: str, episode_seed: int, /, **overrides: Any) -> Planner:
    """The planner ``name`` for one episode of seed ``episode_seed``.

    A planner that samples (``SEEDED_PLANNERS``) samples with the episode's
    seed; a ``seed`` in ``overrides`` wins. Others are built as by ``make_planner``.

    Raises: UnknownPlannerError naming the valid planners.
    """
    if name in SEEDED_PLANNERS:
        overrides.setdefault("seed", int(episode_seed))
    return make_planner(name, **overrides)
