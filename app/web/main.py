"""The FastAPI app of the peekpass dashboard.

Operators watch and steer the risk-aware peek-and-pass planner of Sharma & How
("Look Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation
in Crowded Hallways"). ``create_app()`` builds the settings (``PEEKPASS_*``),
the runtime (backend, planner, safety governor, control loop) and, unless
switched off, the viser 3D view; the loop starts and stops with the app's
lifespan. Routes live in ``app.web.routes``, one router per resource.
"""

from __future__ import annotations

import gc
import json
import logging
import math
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from app.runtime.loop import Runtime
from app.runtime.store import open_recorder
from app.settings import Settings
from app.web.api_docs import mount_api_docs
from app.web.csp import ContentSecurityPolicy
from app.web.estop_listener import EstopListener
from app.web.http_guard import MAX_BODY_BYTES
from app.web.pacing import RequestPacer
from app.web.recordings import open_recordings
from app.web.replay import mount_replays
from app.web.routes import control, health, missions, params, runs, sim, state, stream, tuning
from app.web.security import DEFAULT_ALLOWED_HOSTS, AccessControl, AccessPolicy, docs_enabled
from app.web.static import STATIC_DIR
from app.web.tuning import open_tuning

log = logging.getLogger(__name__)

#: longest echoed input in a 422 answer; longer ones are summarised, not echoed [characters]
MAX_ECHO_CHARS = 200


def _json_safe(value: Any) -> Any:
    """Replace NaN/inf (e.g. echoed bad input) with their text so the 422 body stays JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def _short_input(error: Any) -> Any:
    """An error with its echoed ``input`` summarised when long, so a huge body is never echoed."""
    if not isinstance(error, dict) or "input" not in error:
        return error
    text = json.dumps(error["input"], default=str)
    if len(text) <= MAX_ECHO_CHARS:
        return error
    return {**error, "input": f"{type(error['input']).__name__} of {len(text)} characters, not echoed"}


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    errors = exc.errors() if isinstance(exc, RequestValidationError) else []
    detail = [_short_input(e) for e in _json_safe(jsonable_encoder(errors))]
    return JSONResponse(status_code=422, content={"detail": detail})


def _start_estop_listener(settings: Settings, runtime: Runtime, policy: AccessPolicy) -> Any:
    """The reserved e-stop listener (``app.web.estop_listener``), or None when off or unbindable."""
    if not settings.estop_listener:
        return None

    try:
        listener = EstopListener(runtime, policy, settings.estop_host, settings.estop_port).start()
    except OSError as exc:
        log.error("reserved e-stop listener NOT running: cannot bind %s:%d (%s); "
                  "only POST /api/estop on the HTTP server can stop the robot",
                  settings.estop_host, settings.estop_port, exc)
        return None
    log.info("reserved e-stop listener on http://%s:%d/estop", settings.estop_host, listener.port)
    runtime.fault_checks.append(listener.problem)  # should it ever stop: a fault, the robot holds
    return listener


def create_app(settings: Settings | None = None, *, runtime: Runtime | None = None) -> FastAPI:
    """Build the app.

    Args:
        settings: app settings; read from ``PEEKPASS_*`` variables when None.
        runtime: an already-built runtime (tests inject one with a custom backend).
    """
    settings = settings or Settings()
    token = settings.token.get_secret_value() if settings.token is not None else None
    hosts = (*DEFAULT_ALLOWED_HOSTS, settings.host) if settings.host not in ("0.0.0.0", "::") \
        else DEFAULT_ALLOWED_HOSTS
    policy = AccessPolicy.build(token, settings.allowed_origins, hosts)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        rt = runtime if runtime is not None else Runtime(settings)
        app.state.runtime = rt
        app.state.store, recorder = open_recorder(settings, rt)
        app.state.recordings = open_recordings(settings, rt, recorder, policy)
        app.state.tuning = open_tuning(settings, app.state.store.path if app.state.store else None)
        # Everything built so far (modules, torch, the planner) lives as long as the server:
        # moved out of the collector's sight, a full collection triggered by web garbage scans
        # only what came after, not the whole heap with the GIL held (0.3-0.7 s stalls of the
        # control loop under a REST flood, issue 29). Before the loop and the drive start: the
        # collection here holds the GIL for as long.
        gc.collect()
        gc.freeze()
        rt.start()
        app.state.estop_listener = _start_estop_listener(settings, rt, policy)
        viz = None
        if settings.viser:
            try:
                # optional dependency: viser, only when the 3D view is on
                from app.web.viz.scene import VizScene

                viz = VizScene(rt, host=settings.viser_host, port=settings.viser_port,
                               policy=policy)
                viz.start()
            except Exception:  # noqa: BLE001 - the dashboard works without the 3D view
                log.exception("viser 3D view failed to start")
                viz = None
        app.state.viz = viz
        try:
            yield
        finally:
            if app.state.tuning is not None:
                app.state.tuning.close()
            if viz is not None:
                viz.stop()
            if app.state.estop_listener is not None:
                app.state.estop_listener.stop()
            rt.stop()
            if app.state.recordings is not None:
                app.state.recordings.close()
            if recorder is not None:
                recorder.close(rt)
            gc.unfreeze()  # collectable again (an app built in a longer-lived process, e.g. tests)

    docs = docs_enabled(settings.host, settings.docs)
    app = FastAPI(
        title="peekpass",
        description="Risk-aware peek-and-pass navigation: live planner, safety governor, stream.",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,  # /docs: app.web.api_docs (local assets, no CDN); no /redoc
        redoc_url=None,
        openapi_url="/openapi.json" if docs else None,
        max_body_size=MAX_BODY_BYTES,  # a 413 before a larger body is read
    )
    app.add_middleware(AccessControl, policy=policy)
    # outside the access rules: junk is paced too (the e-stop never is), see app.web.pacing
    app.add_middleware(RequestPacer, rate_per_s=settings.http_rate_per_s, burst=settings.http_burst)
    app.add_middleware(ContentSecurityPolicy)  # outermost: refusals (and pacing's 429s) carry it too
    if docs:
        mount_api_docs(app, "/openapi.json")
    app.state.settings = settings
    app.add_exception_handler(RequestValidationError, _validation_error)
    for module in (health, state, params, missions, control, sim, stream, runs, tuning):
        app.include_router(module.router)
    mount_replays(app, settings)  # GET /api/replay/{run id}: the history page's replays

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app
