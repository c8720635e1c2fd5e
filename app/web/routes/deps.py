"""Dependency aliases shared by the routers (``RuntimeDep``) and error helpers.

The web layer only translates between HTTP and ``app.runtime.loop.Runtime`` calls
for the peek-and-pass planner of Sharma & How ("Look Before You Leap", MIT).
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, HTTPException
from starlette.requests import HTTPConnection

from app.runtime.loop import Runtime
from app.settings import Settings


def get_runtime(conn: HTTPConnection) -> Runtime:
    runtime: Runtime = conn.app.state.runtime
    return runtime


def get_settings(conn: HTTPConnection) -> Settings:
    settings: Settings = conn.app.state.settings
    return settings


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


def unprocessable(loc: tuple[str | int, ...], message: str, kind: str = "value_error") -> HTTPException:
    """A 422 shaped like FastAPI's own validation errors, naming the field in ``loc``."""
    detail: list[dict[str, Any]] = [{"loc": ["body", *loc], "msg": message, "type": kind}]
    return HTTPException(status_code=422, detail=detail)
