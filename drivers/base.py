"""The one hardware seam: ``RobotBackend``, implemented by the simulator and the CAN driver.

Shared logic (finite-command checks, lifecycle, context management) lives here
once; each backend fills in the small ``_start``/``_observe``/``_send``/
``_advance``/``_close`` hooks. Backends are chosen by name from ``BACKENDS``
and imported only when asked for, so ``backend=sim`` runs without CAN hardware.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from planner.state import Command, Observation


class BackendError(Exception):
    """Base class of every backend error."""


class BackendInitError(BackendError):
    """The backend could not be opened or configured."""


class BackendTimeout(BackendError):
    """The backend did not answer in time (e.g. heartbeat loss)."""


class MotorFault(BackendError):
    """A motor controller reported a fault; latched until an explicit reset."""


class UnknownBackendError(BackendError, ValueError):
    """No backend is registered under the requested name."""


@dataclass(frozen=True)
class DriveStatus:
    """Drive health as shown to operators.

    Attributes:
        state: ``"ready"``, ``"idle"``, ``"fault"`` or ``"closed"``.
        faults: human-readable reasons of active (latched) faults.
        details: backend-specific numbers (e.g. per-axis heartbeat age [s]).
    """

    state: str = "ready"
    faults: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def faulted(self) -> bool:
        return bool(self.faults)


class RobotBackend(ABC):
    """Abstract robot backend. Use as a context manager.

    Call order per control tick: ``observe()`` -> (plan, govern) -> ``send(cmd)``
    -> ``advance(dt_s)``. ``advance`` moves simulated time; on hardware it only
    lets the simulated parts (humans, sensors) catch up with wall time.
    """

    name: str = "base"

    def __init__(self) -> None:
        self._started = False
        self._closed = False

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
            return DriveStatus(state="closed")
        return self._status()

    def reset_faults(self) -> None:
        """Explicit operator reset of latched faults (e.g. ODrive Clear_Errors)."""
        self._require_open()
        self._reset_faults()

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


#: name -> (module, class); imported only when asked for.
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.backend", "SimBackend"),
    "can": ("drivers.odrive", "OdriveBackend"),
}


def backend_class(name: str) -> type[RobotBackend]:
    """The backend class registered under ``name``.

    Raises: UnknownBackendError naming the valid backends.
    """
    try:
        module_name, class_name = BACKENDS[name]
    except KeyError:
        valid = ", ".join(sorted(BACKENDS))
        raise UnknownBackendError(f"unknown backend {name!r}; valid backends: {valid}") from None
    module = importlib.import_module(module_name)
    cls: type[RobotBackend] = getattr(module, class_name)
    return cls
