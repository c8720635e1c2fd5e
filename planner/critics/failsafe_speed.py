"""Fail-safe speed critic: ``c_failsafe_speed`` times the speed the fail-safe would withhold ahead.

Not in Sharma & How's J (a departure, "Fail-safe speed term" in docs/PLANNER.md). The
fail-safe (``planner.failsafe``) admits a candidate only if its contingency keeps ahead of
everyone hidden, so near unseen space the robot's speed is capped by the travel-time field
T(p). The other terms do not see that cap: a robot that dodged someone towards a door keeps
its line past the door at walking pace, when a step to the middle of the hallway would let it
go faster. This term prices, at a few points of each candidate's first seconds, how far the
speed the field would allow there falls short of the top speed, in the same currency as the
cap (a speed), so the planner prefers places where the fail-safe lets it move.

At a point p the allowed speed is approximated by braking in place:
``v_ok(p) = min(v_max, a_brake * max(0, T(p) - latency - tick))``. It is a heuristic for the
cost, never the test: admissibility stays the fail-safe's own (``FailsafeTick.admissible``).
Points outside the field's window carry no information and are not scored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.critics.base import Critic, CriticParams, TickContext

#: Times along the horizon at which the allowed speed is looked up [s].
LOOKUP_TIMES_S: tuple[float, ...] = (0.5, 1.0, 1.5)


def withheld_speed_fraction(ctx: TickContext) -> np.ndarray:
    """``(N,)`` mean over ``LOOKUP_TIMES_S`` of ``1 - v_ok / v_max`` at each free candidate's
    position (0 at the others, and everywhere when the fail-safe is off).

    Args:
        ctx: the tick; its ``failsafe`` holds the travel-time field.
    """
    out = np.zeros(ctx.size)
    tick = ctx.failsafe
    if tick is None or ctx.free.size == 0 or not ctx.v_max_mps > 0:
        return out
    params = ctx.params
    field = tick.field
    steps = ctx.xy.shape[1]
    index = sorted({min(steps, max(1, round(t / params.dt_s))) - 1 for t in LOOKUP_TIMES_S})
    xy = ctx.free_xy[:, index, :]
    row, col = field.grid.world_to_cell(xy)
    inside = (row >= 0) & (row < field.grid.rows) & (col >= 0) & (col < field.grid.cols)
    t_s = np.full(row.shape, np.inf)
    t_s[inside] = field.time_s[row[inside], col[inside]]
    brake = tick.limits.motion.a_brake_mps2
    slack = np.maximum(0.0, t_s - tick.limits.latency_s - tick.limits.tick_s)
    v_ok = np.minimum(ctx.v_max_mps, brake * slack)
    short = np.where(inside, 1.0 - v_ok / ctx.v_max_mps, 0.0)
    counted = np.maximum(1, inside.sum(axis=1))
    out[ctx.free] = short.sum(axis=1) / counted
    return out


@dataclass(frozen=True)
class FailsafeSpeedParams(CriticParams):
    """What ``c_failsafe_speed withheld_speed_fraction`` reads.

    Attributes:
        c_failsafe_speed: weight of the term.
    """

    c_failsafe_speed: float


class FailsafeSpeedCritic(Critic):
    """``c_failsafe_speed * withheld_speed_fraction`` of the free candidates."""

    name = "failsafe_speed"
    weight = "c_failsafe_speed"
    params = ("c_failsafe_speed",)
    view = FailsafeSpeedParams

    def score(self, ctx: TickContext) -> np.ndarray:
        weight = ctx.shared(FailsafeSpeedParams.of_tick).c_failsafe_speed
        if weight == 0.0:
            return np.zeros(ctx.size)
        return weight * withheld_speed_fraction(ctx)
