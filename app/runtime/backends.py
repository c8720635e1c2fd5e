"""Building the robot backend the settings name: the one place that wires ``sim`` and ``drivers``.

``sim`` and ``drivers`` both implement ``backend.RobotBackend`` and never
import each other. Hardware that overlays a simulated world (``uses_world``,
the CAN drive) gets one built here from the simulator, for the settings'
scenario and seed.
"""

from __future__ import annotations

import logging

from app.settings import Settings
from backend import RobotBackend, SimulatedWorld, backend_class

log = logging.getLogger(__name__)


def simulated_world(scenario: str, seed: int = 0) -> SimulatedWorld:
    """The simulator's world for ``scenario`` (its robot is then driven from odometry),
    with goals as missions (legs of one episode, see ``sim.backend``).

    Falls back to ``drivers.world.OpenFloorWorld`` when the simulator is not installed.
    Raises: sim.scenarios.ScenarioError for an unknown scenario.
    """
    try:
        # optional dependency: the simulator (the fallback below runs without it)
        from sim.backend import SimBackend
    except ImportError:
        # optional dependency: the simulator's absence
        from drivers.world import OpenFloorWorld

        log.warning("simulator not available: the CAN backend runs on an empty open floor")
        return OpenFloorWorld()
    return SimBackend(scenario, seed=seed, missions=True)


def build_backend(settings: Settings) -> RobotBackend:
    """The backend named by ``settings.backend``, with a simulated world when it uses one.

    Raises:
        backend.UnknownBackendError: no backend of that name.
        ValueError: inconsistent settings (e.g. an unknown scenario, bad CAN nodes).
    """
    cls = backend_class(settings.backend)
    world = simulated_world(settings.scenario, settings.seed) if cls.uses_world else None
    return cls.from_settings(settings, world=world)
