"""``peekpass bench TARGET``: each target is a module with ``run(args) -> int``.

Benchmarks of the planner, simulator, predictor and sweep engines live in the top-level
``bench`` package, which never imports ``app``; those of the web app itself
(``stream``, ``load``) and the CAN drive under the app's safety governor
(``can``) live here in ``app.bench``. This table is the one place that names
them all.
"""

from __future__ import annotations

import argparse
import importlib

from experiments.errors import UsageError

#: target -> module holding ``run(args) -> int`` (order: as ``peekpass bench --help`` lists them)
BENCHMARKS: dict[str, str] = {
    "sim": "bench.sim",
    "crowd-models": "bench.crowd_models",
    "planner": "bench.planner",
    "predictor": "bench.predictor",
    "sweep": "bench.sweep",
    "tracker": "bench.tracker",
    "stream": "app.bench.stream",
    "load": "app.bench.load",
    "tuning": "app.bench.tuning",
    "can": "app.bench.can",
}


#: ``bench load --busy N``: the loop's deadlines beside busy processes, not the client load
BUSY_LOAD = "app.bench.busy"


def cli_bench(args: argparse.Namespace) -> int:
    name = BUSY_LOAD if args.target == "load" and getattr(args, "busy", None) is not None else None
    try:
        module = importlib.import_module(name or BENCHMARKS[args.target])
    except (KeyError, ModuleNotFoundError):
        raise UsageError(f"benchmark {args.target!r} is not available yet") from None
    code: int = module.run(args)
    return code
