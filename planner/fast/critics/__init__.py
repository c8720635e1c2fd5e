"""Compiled loops of ``planner.critics`` (``fast/critics/X.py`` for ``critics/X.py``)."""
