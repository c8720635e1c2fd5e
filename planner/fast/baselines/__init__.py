"""Compiled loops of ``planner.baselines`` (``fast/baselines/X.py`` for ``baselines/X.py``)."""
