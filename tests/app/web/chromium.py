"""Debian's Chromium for the browser tests, and the pages they open.

Skipped when /usr/bin/chromium is absent (``make browser-deps`` installs it).
``browser`` (tests/app/web/conftest.py) launches one Chromium per test file;
every page a test opens comes in a browser context of its own (cookies,
storage, routes, the CSP bypass), closed with the page.

Why per file, not once per pytest-xdist worker: while Playwright's sync API is
open the main thread counts as running an asyncio loop, which breaks
``asyncio.run`` in the test files after it on the same worker
(tests/app/web/test_stream.py, recording/test_foxglove_live.py). A Chromium
started once and reached over CDP (``connect_over_cdp``) avoids that, but its
pages opened over twice as slowly as a launched browser's (docs/BENCHMARKS.md,
"Fresh-clone make test"), which costs more than the launch it saves.

Pages opened with ``bypass_csp``: Playwright's polling ``wait_for_function``
evaluates its predicate as a string, which the app's Content-Security-Policy
refuses; tests/app/web/test_csp.py opens every page under the policy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
#: the marks of every browser test file (``pytestmark = BROWSER``)
BROWSER = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium not installed"),
]
#: the page size most tests use
VIEWPORT = {"width": 1400, "height": 950}
#: records Content-Security-Policy violations in a page (installed before any page script runs)
VIOLATIONS = ("window.__csp = []; document.addEventListener('securitypolicyviolation', "
              "(e) => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI));")


def open_page(browser: Any, url: str, ready: str | None = None, *, viewport: dict[str, int] | None = None,
              bypass_csp: bool = True, timeout_ms: int = 10_000) -> tuple[Any, list[str]]:
    """A new page (in a context of its own) at ``url``, and the list its page errors go to.

    Args:
        browser: the test file's ``browser``.
        url: what to open.
        ready: a selector to wait for once loaded (none: no wait).
        viewport: the page size (``VIEWPORT`` when none).
        bypass_csp: open the page with the app's Content-Security-Policy off (module docstring).
        timeout_ms: longest wait for ``ready`` [ms].
    """
    page = browser.new_page(viewport=viewport or VIEWPORT, bypass_csp=bypass_csp)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    if ready is not None:
        page.wait_for_selector(ready, timeout=timeout_ms)
    return page, errors


def open_dashboard(browser: Any, url: str, timeout_ms: int = 10_000) -> tuple[Any, list[str]]:
    """The live dashboard at ``url``, once its WebSocket is connected and the first frame drawn."""
    page, errors = open_page(browser, url + "/", "body[data-connected='1']", timeout_ms=timeout_ms)
    page.wait_for_function("Number(document.body.dataset.seq || 0) > 0", timeout=timeout_ms)
    return page, errors
