"""Operation count of one peek-and-pass planning tick, from its parameters alone.

The planner of Sharma & How ("Look Before You Leap", §IV) scores every
candidate of its primitive tree against every hypothetical human (Psi) and
every predicted sample of every tracked human, at every rollout step, after
building a local costmap around the candidates. Its cost per tick therefore
grows as

    N_candidates * T * (psi_samples + H * prediction_samples)
      + OPS_PER_CELL * costmap cells
      + REVEAL_OPS * N_candidates * ceil(T / reveal_check_steps) * psi_samples

with ``N_candidates`` the primitive tree's size, ``T`` the rollout steps and
``H`` the tracked humans. The costmap and reveal weights are in units of one
candidate-step-sample operation, measured with ``PeekPassPlanner`` on the
synthetic four-walker hallway of ``app.runtime.tick_budget.calibrate_s_per_op`` (0.94 ns
per operation there): a costmap cell (building the window, its inflation band,
the local map's visibility) costs about 16 of them (0.02 m, 0.01 m and 0.006 m
cells: 15, 14 and 12.5 ns per cell), one reveal check of one candidate against
one hypothetical human about 1.5 (``reveal_check_steps`` 1 against 5: +4.3 ms
over 526 x 24 x 256 more checks).
The footprint ranges did not change the tick time measurably (3.1 ms at 8/12 m
and at 50 m) and are not counted. This module counts those operations (pure; no
timing); ``app.runtime.tick_budget`` turns the count into seconds with a constant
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

#: cost of one costmap cell, in candidate-step-sample operations (measured, see above)
OPS_PER_CELL = 16.0
#: cost of one reveal check of one candidate against one hypothetical human, same unit
REVEAL_OPS = 1.5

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
    "reveal_check_steps",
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
        ``N * T * (psi_samples + H * prediction_samples)``, plus the costmap cells and the
        reveal checks in the same unit (a count; see the module docstring).
    """
    candidates = candidate_count(params)
    per_step = params.psi_samples + max(0, humans) * params.prediction_samples
    checks = math.ceil(params.horizon_steps / params.reveal_check_steps)
    reveal = REVEAL_OPS * candidates * checks * params.psi_samples
    return (float(candidates * params.horizon_steps * per_step)
            + OPS_PER_CELL * costmap_cells(params) + reveal)
