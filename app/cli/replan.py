"""``peekpass replan``: re-plan a recording open loop (``recording.replan``) and print the differences."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from experiments.errors import UsageError
from planner.registry import UnknownPlannerError
from recording.replan import replan


def cli_replan(args: argparse.Namespace) -> int:
    """``peekpass replan``: print the per-tick differences; exit 1 when any tick differs."""
    if not Path(args.file).is_file():
        raise UsageError(f"no such file: {args.file}")
    try:
        report = replan(args.file, args.planner, tolerance=args.tolerance)
    except UnknownPlannerError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(report.as_dict(), sort_keys=True))
    else:
        note = " (truncated file)" if report.truncated else ""
        print(f"{report.file}{note}: {report.ticks} ticks recorded with {report.recorded_planner!r}, "
              f"re-planned with {report.planner!r}: {len(report.diffs)} differ")
        for d in report.diffs:
            parts = [f"{k} {_text(d.recorded[k])} -> {_text(d.replanned[k])}" for k in d.fields]
            print(f"  seq {d.seq:5d}  t {d.time_s:7.2f} s  " + "; ".join(parts))
    return 1 if report.diffs else 0


def _text(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
