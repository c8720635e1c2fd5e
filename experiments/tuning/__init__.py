"""Risk tuning: sweep planner parameters over a grid and find the speed-safety Pareto front.

The workbench of issue 19 for the peek-and-pass planner of Sharma & How ("Look
Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation in
Crowded Hallways"): ``grid`` turns ranges into episodes, ``engine`` runs them on
the sweep machinery (``experiments.sweeps.runner``) into ``store``, ``pareto``
scores them and marks the front, ``cli`` is ``peekpass tune``.
"""

from __future__ import annotations
