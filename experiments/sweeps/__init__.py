"""Experiment sweeps that reproduce the paper's results R1-R5: runner, figures, plots, summaries.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways".
"""

from __future__ import annotations

from experiments.sweeps.cli import cli_sweep, sweep
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.figures import FIGURES, SweepOptions
from experiments.sweeps.runner import EpisodeOutcome, EpisodeStore, run_sweep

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
