"""Operation count of one peek-and-pass planning tick, from its parameters alone.

The planner of Sharma & How ("Look Before You Leap", §IV) scores every
candidate of its primitive tree against every hypothetical human (Psi) and
every predicted sample of every tracked human, at every rollout step, after
building a local costmap around the candidates. Its cost per tick therefore
grows as

    N_candidates * T * (psi_samples + H * prediction_samples) + costmap cells

with ``N_candidates`` the primitive tree's size, ``T`` the rollout steps and
``H`` the tracked humans. This module counts those operations (pure; no
timing); ``app.tick_budget`` turns the count into seconds with a constant
measured on the machine, and refuses parameter sets that would not fit the
control tick.
"""

from __future__ import annotations

import math

from planner.config import PlannerParams

#: tracked humans assumed when a parameter set is judged (a crowded hallway view)
REFERENCE_HUMANS = 4
#: robot top speed assumed for the costmap window when ``v_max_mps`` is None [m/s]
REFERENCE_V_MAX_MPS = 3.0
#: robot radius assumed for the costmap margin [m]
REFERENCE_ROBOT_RADIUS_M = 0.3

#: the parameters the count depends on (the ones a refusal can name)
COST_FIELDS: tuple[str, ...] = (
    "psi_samples",
    "prediction_samples",
    "first_speed_levels",
    "first_turn_levels",
    "branch_speed_levels",
    "branch_turn_levels",
    "horizon_s",
    "dt_s",
    "primitive_duration_s",
    "costmap_resolution_m",
    "human_top_speed_mps",
    "psi_time_constant_s",
    "inflation_m",
    "v_max_mps",
)


def candidate_count(params: PlannerParams) -> int:
    """Candidates of the primitive tree (``planner.primitives.build_library``), the stop included."""
    first = params.first_speed_levels * params.first_turn_levels
    primitives = max(1, math.ceil(params.horizon_steps / params.steps_per_primitive))
    if primitives == 1:
        return 1 + first
    return 1 + first * params.branch_speed_levels * params.branch_turn_levels


def costmap_cells(params: PlannerParams) -> float:
    """Cells of the local costmap window around the candidates (as ``peek_pass`` sizes it)."""
    v_max = params.v_max_mps or REFERENCE_V_MAX_MPS
    margin = params.human_top_speed_mps * min(params.horizon_s, 2.0 * params.psi_time_constant_s)
    margin = max(margin, params.inflation_m + REFERENCE_ROBOT_RADIUS_M) + params.costmap_resolution_m
    side_m = 2.0 * (v_max * params.horizon_s + margin)
    return (side_m / params.costmap_resolution_m) ** 2


def operation_count(params: PlannerParams, humans: int = REFERENCE_HUMANS) -> float:
    """Elementary operations of one tick with ``params`` and ``humans`` tracked humans.

    Args:
        params: planner parameters.
        humans: tracked humans H.

    Returns:
        ``N * T * (psi_samples + H * prediction_samples) + costmap cells`` (a count).
    """
    per_step = params.psi_samples + max(0, humans) * params.prediction_samples
    return float(candidate_count(params) * params.horizon_steps * per_step) + costmap_cells(params)
