"""Constructing the peek planner compiles every kernel of its tick, so the first live tick compiles nothing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = r"""
import dataclasses
import json

import importlib
import pkgutil

import numpy as np
import numba
from planner import fast as fast_package
from planner.registry import make_planner
from planner.state import RobotState
from planner.synthetic import Walker, hallway_observation


MODULES = [importlib.import_module(info.name) for info in pkgutil.walk_packages(fast_package.__path__, "planner.fast.")]


def compiled():
    out = {}
    for module in MODULES:
        for name, value in vars(module).items():
            if hasattr(value, "signatures") and hasattr(value, "py_func"):
                out[f"{module.__name__}.{name}"] = len(value.signatures)
    return out


planners = [make_planner(name) for name in ("peek", "nopeek", "peek-frontier", "distilled")]
planners[-1].defer_labels = frozenset()  # the guard runs whatever the label head says
before = compiled()
walkers = tuple(Walker(x, y, v, 0.0) for x, y, v in ((12.0, -0.75, 0.5), (16.0, 0.75, -1.2), (7.0, -0.6, 1.4)))
obs = hallway_observation(RobotState(10.0, -0.75, 0.05, 1.5), walkers, goal_x_m=40.0, track_hidden=True)
# Laser hits on a wall and on an obstacle the map lacks (the costmap's hit filter, planner.mapping).
obs = dataclasses.replace(obs, laser_W=np.array([[12.0, -1.5], [14.0, 0.0], [12.1, -0.75]]))
for planner in planners:
    planner.plan(obs)
print(json.dumps({"before": before, "after": compiled()}))
"""


def test_the_first_tick_after_construction_compiles_no_kernel() -> None:
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=300, check=True,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"},
    )
    counts = json.loads(run.stdout.strip().splitlines()[-1])
    assert counts["before"], "no compiled kernels found"
    grew = {k: (counts["before"][k], v) for k, v in counts["after"].items() if v != counts["before"].get(k)}
    assert grew == {}
