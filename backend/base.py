"""The one hardware seam: ``RobotBackend``, implemented by the simulator and the CAN driver.

Modelled on python-can's ``BusABC``: few abstract hooks, the shared logic
(finite-command checks, lifecycle, context management) once here, and every
optional capability a member with a default, so callers never probe a
backend with ``getattr``. Each backend fills in ``_observe`` and ``_send``
(and, when it has them, ``_start``/``_advance``/``_status``/
``_reset_faults``/``_close``); a backend with a simulated episode also
overrides the episode members (``done``, ``reset``, ``set_goal``,
``metrics``, ...) and ``truth()``. Hardware alone keeps the defaults: the
episode never ends, there is nothing to reset, no metrics and no ground truth.

``SimulatedWorld`` (hardware in the loop) is the simulated surroundings a
hardware backend overlays: with the CAN drive, the robot moves for real (its
pose comes from wheel odometry) while the hallway, the humans, the sensors and
the episode come from a simulated world. The hardware backend hands the world
its pose before every observation (``set_robot_state``) and forwards the
episode members (``done``, ``reset``, ``set_goal``, ``metrics``, ``truth`` ...)
to it. ``sim.backend.SimBackend`` is one, ``drivers.world.OpenFloorWorld`` (an
empty floor, for when no simulator is installed) another. ``app`` builds the
world and passes it in, so ``drivers`` never imports ``sim``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from types import TracebackType
from typing import Any, ClassVar

from backend.drive import DriveState, DriveStatus
from backend.errors import BackendError, BackendInitError, BackendNotSupported
from backend.truth import GroundTruth
from planner.state import Command, Observation, RobotState


class RobotBackend(ABC):
    """Abstract robot backend. Use as a context manager.

    Call order per control tick: ``observe()`` -> (plan, govern) -> ``send(cmd)``
    -> ``advance(dt_s)``. ``advance`` moves simulated time; on hardware it only
    lets the simulated parts (humans, sensors) catch up with wall time.

    Attributes:
        name: the name the backend is registered under (``BACKENDS``).
        uses_world: True for hardware that overlays a simulated world
            (``SimulatedWorld``, below) on its real robot; the app then
            builds one and passes it to ``from_settings``.
    """

    name: str = "base"
    uses_world: ClassVar[bool] = False

    def __init__(self) -> None:
        self._started = False
        self._closed = False

    @classmethod
    def from_settings(cls, settings: Any, world: SimulatedWorld | None = None) -> RobotBackend:
        """Build from the app's settings (``PEEKPASS_*`` names, see ``app.settings``).

        Args:
            settings: the app's settings object (read by attribute name).
            world: the simulated surroundings, for a class with ``uses_world``.

        Raises:
            BackendInitError: this backend cannot be built from settings.
        """
        raise BackendInitError(f"the {cls.name} backend cannot be built from settings")

    # -- lifecycle ---------------------------------------------------------
    def start(self) -> None:
        """Open the backend. Raises: BackendInitError."""
        if self._closed:
            raise BackendInitError(f"{self.name} backend is closed")
        if not self._started:
            self._start()
            self._started = True

    def close(self) -> None:
        """Stop motion and release resources. Never raises."""
        if self._closed:
            return
        self._closed = True
        try:
            self._close()
        except Exception:  # noqa: BLE001 - close must not raise
            pass

    def __enter__(self) -> RobotBackend:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- per tick ----------------------------------------------------------
    def observe(self) -> Observation:
        """Current observation. Raises: BackendError."""
        self._require_open()
        return self._observe()

    def send(self, command: Command) -> None:
        """Send a twist. Non-finite commands become a stop.

        Raises: BackendError (e.g. MotorFault) when the drive refuses it.
        """
        self._require_open()
        if not command.is_finite():
            command = Command.stop()
        self._send(command)

    def advance(self, dt_s: float) -> None:
        """Let backend time move on by ``dt_s`` [s]."""
        self._require_open()
        self._advance(dt_s)

    def status(self) -> DriveStatus:
        """Drive health; never raises."""
        if self._closed:
            return DriveStatus(state=DriveState.CLOSED)
        return self._status()

    def reset_faults(self) -> None:
        """Explicit operator reset of latched faults (e.g. ODrive Clear_Errors)."""
        self._require_open()
        self._reset_faults()

    # -- the episode (a simulated world; defaults for hardware alone) --------
    @property
    def done(self) -> bool:
        """Whether the episode ended (goal, collision or time limit). Default: never."""
        return False

    @property
    def outcome(self) -> str | None:
        """How the episode ended (``"success"``, ``"collision"``, ``"timeout"``), None while it runs."""
        return None

    @property
    def seed(self) -> int | None:
        """The episode's seed (None without a simulated world)."""
        return None

    @property
    def scenario_name(self) -> str | None:
        """The episode's scenario (None without a simulated world)."""
        return None

    @property
    def hallway_length_m(self) -> float | None:
        """Hallway extent along x [m], from x = 0 (None when the backend does not know it)."""
        return None

    @property
    def hallway_width_m(self) -> float | None:
        """Hallway width [m], centred on y = 0 (None when the backend does not know it)."""
        return None

    def reset(
        self,
        scenario: str | None = None,
        seed: int | None = None,
        human_speed: float | None = None,
        width_m: float | None = None,
        density: float | None = None,
    ) -> None:
        """Start a fresh episode; arguments left as None keep their current values.

        Raises:
            BackendNotSupported: the backend has no simulated world (the default).
        """
        raise BackendNotSupported(f"the {self.name} backend has no simulated world to reset")

    def set_goal(  # noqa: B027 - optional
        self, xy_W: tuple[float, float] | None, tolerance_m: float | None = None
    ) -> None:
        """Set (or clear, with None) the episode's goal in ``W`` [m], reached within
        ``tolerance_m`` [m] (None: the backend's own). Default: ignored."""

    @property
    def goal_reached(self) -> bool | None:
        """Whether the robot has reached the goal set last, judged by the backend at its own
        steps; None when the backend does not judge goals (the default: hardware alone)."""
        return None

    def metrics(self) -> dict[str, Any]:
        """Live metrics of the current episode (see ``sim.metrics``). Default: none."""
        return {}

    def truth(self) -> GroundTruth | None:
        """Simulated humans for display, seen or not. Default: None (no simulated world)."""
        return None

    # -- hooks -------------------------------------------------------------
    def _start(self) -> None:  # noqa: B027 - optional hook
        pass

    @abstractmethod
    def _observe(self) -> Observation: ...

    @abstractmethod
    def _send(self, command: Command) -> None: ...

    def _advance(self, dt_s: float) -> None:  # noqa: B027 - optional hook
        pass

    def _status(self) -> DriveStatus:
        return DriveStatus()

    def _reset_faults(self) -> None:  # noqa: B027 - optional hook
        pass

    def _close(self) -> None:  # noqa: B027 - optional hook
        pass

    def _require_open(self) -> None:
        if self._closed:
            raise BackendError(f"{self.name} backend is closed")
        if not self._started:
            self.start()


class SimulatedWorld(RobotBackend):
    """A backend whose robot pose is set from outside (odometry of real hardware)."""

    @abstractmethod
    def set_robot_state(self, state: RobotState) -> None:
        """Place the robot before the world is sensed (the next ``observe()``)."""
