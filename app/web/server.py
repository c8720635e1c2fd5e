"""``peekpass serve``: the dashboard server (uvicorn) for the peek-and-pass planner.

Serves the app of ``app.web.main`` for Sharma & How's "Look Before You Leap"
planner. CLI flags override ``PEEKPASS_*`` environment settings; the server
binds 127.0.0.1:8000 unless told otherwise.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pydantic import ValidationError
from pydantic_settings import SettingsError

from app.settings import Settings, describe_error, warn_unknown_variables
from app.web.http_guard import uvicorn_config
from app.web.main import create_app
from app.web.ports import check_ports, serve_ports
from app.web.security import InsecureBindError, check_bind
from experiments.errors import UsageError

#: The control loop (planner, simulator) and the web server share one GIL; a
#: 1 ms switch interval (Python's default is 5 ms) bounds how long a planning
#: tick can hold off a REST request or a stream send.
GIL_SWITCH_INTERVAL_S = 0.001


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Environment settings with the given CLI flags laid over them.

    Warns on stderr (and in the log) about ``PEEKPASS_*`` variables that name
    no setting, with the closest valid name.

    Raises: UsageError, one line naming each bad setting (flag or variable) and why.
    """
    overrides: dict[str, Any] = {}
    flags: dict[str, str] = {}
    for flag in ("backend", "host", "port", "scenario", "planner", "predictor", "rear_model", "crowd_model", "viser_port",
                 "estop_port", "foxglove_port"):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[flag] = value
            flags[flag] = "--" + flag.replace("_", "-")
    for flag, name in (("rosbridge", "ros_rosbridge"), ("distro", "ros_distro"), ("people", "ros_people")):
        if getattr(args, flag, None) is not None:
            overrides[name] = getattr(args, flag)
            flags[name] = "--" + flag
    if getattr(args, "no_demo", False):
        overrides["demo"] = False
        flags["demo"] = "--no-demo"
    if getattr(args, "fake_odrive", False):
        overrides["fake_odrive"] = True
        flags["fake_odrive"] = "--fake-odrive"
    warn_unknown_variables(stream=sys.stderr, prefix="peekpass serve: warning: ")
    try:
        # Keyword arguments take precedence over the environment.
        return Settings(**overrides)
    except ValidationError as exc:
        raise UsageError(describe_error(exc, flags)) from None
    except SettingsError as exc:
        raise UsageError(str(exc).replace("\n", " ")) from None


def check_serve_settings(settings: Settings) -> None:
    """Refuse to serve a non-loopback address without a token (see ``app.web.security``).

    Raises: UsageError saying why.
    """

    token = settings.token.get_secret_value() if settings.token is not None else None
    try:
        check_bind(settings.host, token, viser_host=settings.viser_host if settings.viser else None)
        if settings.estop_listener:
            check_bind(settings.estop_host, token)
    except InsecureBindError as exc:
        raise UsageError(str(exc)) from None
    if token is not None and settings.foxglove_port is not None:
        raise UsageError("--foxglove-port (PEEKPASS_FOXGLOVE_PORT) is refused with a token: the "
                         "Foxglove SDK's WebSocket server cannot check the token or the Origin; "
                         "download recordings from /api/runs/{id}/recording instead")


def cli_serve(args: argparse.Namespace) -> int:
    import uvicorn

    settings = settings_from_args(args)
    check_serve_settings(settings)
    check_ports(serve_ports(settings))  # a taken port: one line naming its flag, exit 2
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    app = create_app(settings)
    viser = f", 3D view on http://{settings.viser_host}:{settings.viser_port}" if settings.viser else ""
    estop = (f", reserved e-stop POST http://{settings.estop_host}:{settings.estop_port}/estop"
             if settings.estop_listener else "")
    foxglove = ("" if settings.foxglove_port is None
                else f", Foxglove live on ws://127.0.0.1:{settings.foxglove_port}")
    print(f"peekpass dashboard on http://{settings.host}:{settings.port}{viser}{estop}{foxglove}",
          flush=True)
    # Header deadline, connection cap and size limits: see app.web.http_guard.
    uvicorn.Server(uvicorn_config(app, settings)).run()
    return 0
