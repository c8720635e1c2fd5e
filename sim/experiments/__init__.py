"""Experiment sweeps that reproduce the paper's results R1-R5: runner, figures, plots, summaries.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways".
"""

from __future__ import annotations

from sim.experiments.cli import cli_sweep, sweep
from sim.experiments.config import EpisodeConfig
from sim.experiments.figures import FIGURES, SweepOptions
from sim.experiments.runner import EpisodeOutcome, EpisodeStore, run_sweep

__all__ = [
    "FIGURES",
    "EpisodeConfig",
    "EpisodeOutcome",
    "EpisodeStore",
    "SweepOptions",
    "cli_sweep",
    "run_sweep",
    "sweep",
]
