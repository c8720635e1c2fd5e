"""Where a parametrized test's cases run: ``make test`` or ``make test-slow``.

``make test`` keeps to ten minutes of pytest on the two-core machine (the budget of the README's test command), so a
behaviour test run over several seeds or variants keeps its first case there and sends the
rest to ``make test-slow``, which CI runs too: every case still runs on every submission,
and a quick local run still sees each behaviour once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pytest

SLOW = pytest.mark.slow


def first_fast(cases: Sequence[Any], ids: Sequence[str] | None = None) -> list[Any]:
    """``cases`` for ``pytest.mark.parametrize``: the first unmarked, every other one marked slow.

    A case that is a tuple is one set of arguments (as ``parametrize`` takes it for several
    names); ``ids`` names the cases, one each, when given.
    """
    if ids is not None and len(ids) != len(cases):
        raise ValueError(f"{len(ids)} ids for {len(cases)} cases")
    out = []
    for k, case in enumerate(cases):
        values = case if isinstance(case, tuple) else (case,)
        out.append(pytest.param(*values, marks=() if k == 0 else SLOW, id=None if ids is None else ids[k]))
    return out
