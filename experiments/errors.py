"""Errors shared by the headless tools and the command line (a leaf: imports nothing of ours).

``experiments``, ``bench``, ``training`` and ``app`` all raise ``UsageError``
for bad command-line input; it lives here, below all of them, so that no
package outside ``app/`` has to import ``app/`` to raise it. ``app.cli``
re-exports it and turns it into exit code 2.
"""

from __future__ import annotations


class UsageError(Exception):
    """Bad command-line input: printed without a traceback, exit code 2."""
