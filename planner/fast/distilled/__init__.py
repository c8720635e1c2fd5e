"""Compiled loops of ``planner.distilled`` (``fast/distilled/X.py`` for ``distilled/X.py``)."""
