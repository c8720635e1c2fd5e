"""Errors of the runtime and its mission controller that the web layer turns into HTTP answers.

A leaf module (it imports nothing of ours), so ``app.runtime.loop``,
``app.runtime.mission_controller`` and the routes share it without import cycles.
"""

from __future__ import annotations


class RuntimeError_(Exception):
    """Base of runtime errors the web layer turns into HTTP answers."""


class NotSupported(RuntimeError_):
    """The active backend or planner cannot do this (e.g. sim reset on CAN)."""


class Conflict(RuntimeError_):
    """The request is valid but the runtime's state refuses it now (e.g. a full mission queue)."""


class InvalidRequest(RuntimeError_):
    """A value is outside what the world allows; ``field`` names the culprit."""

    def __init__(self, field_path: tuple[str, ...], message: str) -> None:
        super().__init__(message)
        self.field_path = field_path
        self.message = message


class ParamRefused(RuntimeError_):
    """A valid parameter value the deployment refuses (e.g. below a deploy-time floor);
    ``field`` names the parameter."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message
