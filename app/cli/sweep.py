"""``peekpass sweep``: the sweep of ``experiments.sweeps``, with ``--record`` the chosen episodes recorded afterwards."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from app.settings import Settings
from experiments.recorded import chosen, record_outcome
from experiments.sweeps import cli_sweep as run
from experiments.sweeps.runner import SweepReport


def recorder(which: str) -> Callable[[SweepReport, Path], None]:
    """The ``cli_sweep`` hook that records the ``which`` episodes of the finished sweep."""

    def after(report: SweepReport, out: Path) -> None:
        outcomes = chosen(report, which)
        folder = out / "recordings"
        for outcome in outcomes:
            path, note = record_outcome(outcome, folder, Settings(viser=False, store=False))
            print(f"recorded {outcome.config.scenario} {outcome.config.planner} seed "
                  f"{outcome.config.seed}: {path}" + (f" ({note})" if note else ""))
        print(f"{len(outcomes)} episodes recorded ({which}) under {folder}")

    return after


def cli_sweep(args: argparse.Namespace) -> int:
    """``peekpass sweep``, and with ``--record`` the chosen episodes recorded afterwards."""

    which = getattr(args, "record", None)
    if not which:
        return run(args)
    return run(args, after=recorder(which))
