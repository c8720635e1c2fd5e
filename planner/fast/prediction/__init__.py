"""Compiled loops of ``planner.prediction`` (``fast/prediction/X.py`` for ``prediction/X.py``)."""
