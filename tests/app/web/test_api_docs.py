"""``/docs`` works offline and under the app's Content-Security-Policy.

The page loads only same-origin assets (``app.web.api_docs``); Chromium opens it
with every other origin cut off and must render the API with no CSP violation.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any
from urllib.parse import urljoin, urlsplit

import httpx
import pytest

from app.runtime.loop import Runtime
from app.web.csp import CONTENT_SECURITY_POLICY
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend
from tests.app.serving import serve_runtime
from tests.app.web.chromium import VIOLATIONS

#: what each asset of the docs pages must be served as
CONTENT_TYPES = {".js": "text/javascript", ".css": "text/css", ".png": "image/png"}


@pytest.fixture(scope="module")
def served() -> Iterator[str]:
    runtime = Runtime(fast_settings(demo=False), backend=HallwayBackend(), planner=GoalPlanner())
    for url, _ in serve_runtime(runtime):
        yield url


def _assets(html: str) -> list[str]:
    return re.findall(r'(?:src|href)="([^"]+)"', html)


def test_the_docs_page_references_only_same_origin_assets_and_they_are_served(served: str) -> None:
    page = "/docs"
    answer = httpx.get(served + page, timeout=10.0)
    assert answer.status_code == 200 and answer.headers["content-type"].startswith("text/html")
    assert answer.headers["content-security-policy"] == CONTENT_SECURITY_POLICY
    assert "<script>" not in answer.text  # no inline script: the policy would block it
    assets = _assets(answer.text)
    assert len(assets) == 4  # Swagger UI's CSS, icon and script, the init script
    for ref in assets:
        url = urljoin(served + page, ref)
        assert urlsplit(url).netloc == urlsplit(served).netloc, ref  # same origin, no CDN
        asset = httpx.get(url, timeout=10.0)
        assert asset.status_code == 200, ref
        suffix = ref[ref.rfind("."):]
        assert asset.headers["content-type"].startswith(CONTENT_TYPES[suffix]), (ref, asset.headers)
        assert len(asset.content) > 100


def _offline_page(browser: Any, served: str) -> tuple[Any, list[str], list[str]]:
    """A page that can reach the app's origin only, and the lists of what it tried elsewhere and errors."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    foreign: list[str] = []
    errors: list[str] = []
    origin = urlsplit(served).netloc

    def route(r: Any) -> None:
        if urlsplit(r.request.url).netloc == origin or r.request.url.startswith(("data:", "blob:")):
            r.continue_()
        else:
            foreign.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.add_init_script(VIOLATIONS)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None)
    return page, foreign, errors


@pytest.mark.browser
def test_swagger_ui_renders_offline_under_the_policy(browser: Any, served: str) -> None:
    page, foreign, errors = _offline_page(browser, served)
    page.goto(served + "/docs")
    page.wait_for_selector(".swagger-ui .opblock", timeout=20_000)
    assert "peekpass" in page.locator(".swagger-ui .info .title").inner_text()
    paths = page.locator(".swagger-ui .opblock-summary-path").all_inner_texts()
    assert "/api/params" in [p.strip() for p in paths]
    assert page.evaluate("window.__csp") == [] and errors == [] and foreign == []
    page.close()


def test_redoc_is_not_served(served: str) -> None:
    assert httpx.get(served + "/redoc", timeout=10.0).status_code == 404
