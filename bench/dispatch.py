"""``peekpass bench TARGET``: each target is a module with ``run(args) -> int``.

Every benchmark lives in this package: the planner, simulator, predictor,
tracker and sweep engines measured headless, and the web app itself
(``stream``, ``load``, ``tuning``) and the CAN drive under the safety governor
(``can``). ``bench.child`` serves the app to measure, ``bench.scenes`` holds the
planner's benchmark scene. This table is the one place that names them all;
two options of ``load`` pick another module (``--busy N``: ``bench.busy``,
``--recording compare``: ``bench.load_recording``).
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
    "stream": "bench.stream",
    "load": "bench.load",
    "tuning": "bench.tuning",
    "can": "bench.can",
}


#: ``bench load --busy N``: the loop's deadlines beside busy processes, not the client load
BUSY_LOAD = "bench.busy"
#: ``bench load --recording compare``: the load benchmark twice, mission recording off then on
RECORDING_LOAD = "bench.load_recording"


def _module(args: argparse.Namespace) -> str | None:
    """The module of an option that picks another benchmark than the target's (None: the target's)."""
    if args.target != "load":
        return None
    if getattr(args, "busy", None) is not None:
        return BUSY_LOAD
    return RECORDING_LOAD if getattr(args, "recording", None) == "compare" else None


def cli_bench(args: argparse.Namespace) -> int:
    name = _module(args)
    try:
        module = importlib.import_module(name or BENCHMARKS[args.target])
    except (KeyError, ModuleNotFoundError):
        raise UsageError(f"benchmark {args.target!r} is not available yet") from None
    code: int = module.run(args)
    return code
