"""The backend exception hierarchy: every error a ``RobotBackend`` raises is a ``BackendError``.

Modelled on python-can's ``CanError`` family, so a caller can catch one base
class or tell causes apart: the drive could not be opened, timed out, faulted,
or was asked for something it does not have (a simulator reset on hardware).
"""

from __future__ import annotations


class BackendError(Exception):
    """Base class of every backend error."""


class BackendInitError(BackendError):
    """The backend could not be opened or configured."""


class BackendTimeout(BackendError):
    """The backend did not answer in time (e.g. heartbeat loss)."""


class MotorFault(BackendError):
    """A motor controller reported a fault; latched until an explicit reset."""


class BackendNotSupported(BackendError):
    """The backend lacks this optional capability (e.g. episode reset on hardware alone)."""


class UnknownBackendError(BackendError, ValueError):
    """No backend is registered under the requested name."""
