"""The app factory's stable address: ``uvicorn app.main:create_app --factory``.

The factory itself lives in ``app.web.main``; this module re-exports it so the
address docs/DESIGN.md ("Contracts other tools rely on") names keeps working.
"""

from __future__ import annotations

from app.web.main import create_app
from app.web.static import STATIC_DIR

__all__ = ["STATIC_DIR", "create_app"]
