"""The API docs page (``/docs``: Swagger UI), served offline.

FastAPI's own docs pages load Swagger UI and ReDoc from a CDN and start them
with an inline script: a blank page on a robot without internet, and one the
app's Content-Security-Policy (``app.web.csp``: scripts from this origin only)
would block. This page loads the Swagger UI build the ``fastapi-offline``
package ships, mounted under ``ASSETS_URL``, and starts it from the
project's own script (``static/docs-init.js``), which reads the schema's URL
from the page. ReDoc is not served: its page always loads a logo from its
vendor's site, which an offline robot (and the policy) refuses.
"""

from __future__ import annotations

from html import escape
from pathlib import Path

import fastapi_offline
from fastapi import FastAPI
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["ASSETS_DIR", "ASSETS_URL", "mount_api_docs"]

#: Swagger UI's dist files (swagger-ui-bundle.js, swagger-ui.css, favicon.png)
ASSETS_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
#: where the app serves them
ASSETS_URL = "/docs-assets"

_SWAGGER_PAGE = """<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <title>{title} - Swagger UI</title>
  <link rel="stylesheet" href="{assets}/swagger-ui.css">
  <link rel="icon" href="{assets}/favicon.png">
</head>
<body>
<div id="swagger-ui" data-openapi-url="{openapi}"></div>
<script src="{assets}/swagger-ui-bundle.js"></script>
<script src="/static/docs-init.js"></script>
</body>
</html>
"""


def mount_api_docs(app: FastAPI, openapi_url: str, docs_url: str = "/docs") -> None:
    """Serve Swagger UI at ``docs_url`` from local assets.

    Args:
        app: the app, built with FastAPI's own ``docs_url`` and ``redoc_url`` off.
        openapi_url: where the app serves its OpenAPI schema.
        docs_url: the Swagger UI page.
    """
    fields = {"title": escape(app.title), "assets": ASSETS_URL, "openapi": escape(openapi_url)}
    swagger = _SWAGGER_PAGE.format(**fields)
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS_DIR), name="docs-assets")

    @app.get(docs_url, include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return HTMLResponse(swagger)
