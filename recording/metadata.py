"""What a recording says about itself: the MCAP ``peekpass`` metadata record.

Keys: ``format`` (this layout's version), ``version`` (the peekpass package),
``commit`` (the source checkout's git commit, or ``unknown``), ``scenario``,
``seed``, ``planner``, ``predictor``, ``params`` (JSON), ``source`` (``server``
or ``run``), ``run_id`` and ``created`` (ISO 8601 UTC).
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import subprocess
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

#: version of the channel layout (docs/RECORDING.md)
FORMAT_VERSION = "1"
_ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def source_commit() -> str:
    """The git commit of the source tree, ``unknown`` outside a checkout (looked up once)."""
    try:
        out = subprocess.run(["git", "-C", str(_ROOT), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5.0, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    text = out.stdout.strip()
    return text if out.returncode == 0 and text else "unknown"


def package_version() -> str:
    try:
        return importlib_metadata.version("peekpass")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def file_metadata(*, scenario: str, seed: Any, planner: str, predictor: str, params: dict[str, Any],
                  source: str, run_id: str = "") -> dict[str, str]:
    """The metadata record of one recording (all values strings, as MCAP requires)."""
    return {
        "format": FORMAT_VERSION, "version": package_version(), "commit": source_commit(),
        "scenario": str(scenario), "seed": "" if seed is None else str(seed), "planner": planner,
        "predictor": predictor, "params": json.dumps(params, default=str, sort_keys=True),
        "source": source, "run_id": run_id,
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
