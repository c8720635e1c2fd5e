"""``peekpass bench TARGET``: each target lives in ``app.bench.<target>`` as ``run(args) -> int``."""

from __future__ import annotations

import argparse
import importlib

from experiments.errors import UsageError


def cli_bench(args: argparse.Namespace) -> int:
    try:
        module = importlib.import_module(f"app.bench.{args.target}")
    except ModuleNotFoundError:
        raise UsageError(f"benchmark {args.target!r} is not available yet") from None
    code: int = module.run(args)
    return code
