"""Run peekpass planners inside Farama's highway-env, the simulator the paper used for R1.

Sharma & How ("Look Before You Leap", §V-A) study the exploration-to-
exploitation ratio in HighwayEnv (Leurent, "An environment for autonomous
driving decision-making", 2018) with laned traffic. This adapter builds a
highway-env road whose lanes are walking lanes and whose vehicles are
walking-speed agents driven by highway-env's own IDM model, turns the env's
state into a ``planner.state.Observation`` every tick (ray-cast visibility
with occlusion by the agents, tracks of the agents seen) and feeds the
planner's ``(v, omega)`` back to the env as a continuous acceleration and
steering action.

highway-env and gymnasium are an optional extra (``pip install
'peekpass[highway]'``); they are imported only when an episode runs, and
``require_highway`` says clearly what is missing.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from experiments.highway.config import HighwayLanedConfig

if TYPE_CHECKING:
    from experiments.highway.episode import HighwayEpisodeResult


class HighwayUnavailableError(ImportError):
    """highway-env or gymnasium is not installed."""


def require_highway() -> None:
    """Check that highway-env and gymnasium can be imported.

    Raises:
        HighwayUnavailableError: naming the missing package and the extra to install.
    """
    for module in ("gymnasium", "highway_env"):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise HighwayUnavailableError(
                f"the highway-env adapter needs {module!r}, which is not installed: "
                "pip install 'peekpass[highway]' (highway-env and gymnasium)"
            ) from exc


def run_highway_episode(
    planner: Any, settings: HighwayLanedConfig | None = None, *, seed: int = 0, on_tick: Any = None
) -> HighwayEpisodeResult:
    """Run one laned episode in highway-env with ``planner`` (see ``experiments.highway.episode``)."""
    require_highway()
    # optional dependency: the episode imports highway-env and gymnasium (checked just above)
    from experiments.highway.episode import run_highway_episode as run

    return run(planner, settings or HighwayLanedConfig(), seed=seed, on_tick=on_tick)


__all__ = ["HighwayLanedConfig", "HighwayUnavailableError", "require_highway", "run_highway_episode"]
