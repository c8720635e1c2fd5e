"""Backends chosen by name and imported on demand, like python-can's ``BACKENDS``.

``backend=sim`` therefore runs without python-can or CAN hardware, and an
unknown name fails with ``UnknownBackendError`` listing the valid ones. To add
a backend: subclass ``backend.RobotBackend`` in its own module and add one
line here.
"""

from __future__ import annotations

import importlib

from backend.base import RobotBackend
from backend.errors import UnknownBackendError

#: name -> (module, class); imported only when asked for.
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.backend", "SimBackend"),
    "can": ("drivers.odrive", "OdriveBackend"),
    "ros": ("drivers.ros.backend", "RosBackend"),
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
