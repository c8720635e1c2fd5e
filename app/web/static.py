"""Where the dashboard's page lives: its HTML, JS and CSS (plain files, no build step).

``app/static`` in an installed package (pyproject maps the top-level
``static/`` folder there), else ``static/`` beside ``app/`` in a source
checkout. The live app (``app.web.main``) and the replay app
(``app.web.replay``) both serve it.
"""

from __future__ import annotations

from pathlib import Path

_APP = Path(__file__).resolve().parents[1]
_PACKAGED_STATIC = _APP / "static"
#: the folder of ``index.html``, ``replay.html``, ``app.js``, ...
STATIC_DIR = _PACKAGED_STATIC if _PACKAGED_STATIC.is_dir() else _APP.parent / "static"
