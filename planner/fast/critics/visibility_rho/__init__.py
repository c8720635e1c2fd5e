"""Compiled loops of ``planner.critics.visibility_rho`` (``reveal`` for its ``reveal``)."""
