"""Compiled loop of ``planner.critics.goal``: the goal cost of every candidate.

``goal_cost`` is ``planner.critics.goal.goal_cost``, the mean over the horizon
summed in numpy's pairwise order (``planner.fast.base.block_sum``), for
horizons up to ``GOAL_MAX_STEPS``.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import block_sum, numba

#: Longest horizon whose mean ``goal_cost`` sums as numpy does (one pairwise block).
GOAL_MAX_STEPS = 128

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _goal_cost(xy, gx, gy, gain, linear):  # type: ignore[no-untyped-def]
        n, t_steps = xy.shape[0], xy.shape[1]
        out = np.empty(n)
        row = np.empty(t_steps)
        for a in range(n):
            for t in range(t_steps):
                dx = xy[a, t, 0] - gx
                dy = xy[a, t, 1] - gy
                sq = dx * dx + dy * dy
                row[t] = np.sqrt(sq) if linear else sq
            mean = block_sum(row, 0, t_steps) / t_steps
            out[a] = gain * mean if linear else mean
        return out


def goal_cost(xy: np.ndarray, goal_W: np.ndarray, linear_gain_m: float | None) -> np.ndarray:
    """``planner.critics.goal.goal_cost`` by the compiled loop (horizons up to ``GOAL_MAX_STEPS``)."""
    gain = 1.0 if linear_gain_m is None else float(linear_gain_m)
    return _goal_cost(  # type: ignore[no-any-return]
        xy, float(goal_W[0]), float(goal_W[1]), gain, linear_gain_m is not None
    )

