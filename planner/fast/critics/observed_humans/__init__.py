"""Compiled loops of ``planner.critics.observed_humans`` (``risk`` for its ``risk``)."""
