"""The emergence figure's summary (issue 30): contacts and outcomes per scene, arm and walker-speed class.

Rows are split by walker speed into those at most the hidden-speed bound
(judged by ``summary.EMERGENCE_RULE``) and faster ones (reported apart). An
arm is the planner with its stack (``shipped``: planner and governor, ``raw``:
the planner alone; rows without the key are raw). Outcomes are given in the
three-way form success / collision / stuck-or-timeout.
"""

from __future__ import annotations

from collections.abc import Sequence

from experiments.sweeps.stats import Row, bootstrap_mean, group, time_to_goal
from experiments.sweeps.summary import (
    EMERGENCE_BOUND_MPS,
    EMERGENCE_RULE,
    _count,
    _table,
    emergence_stack,
    emergence_verdict,
    three_way,
    within_bound,
)

_ORDER = {name: i for i, name in enumerate(("peek", "nopeek", "blind"))}


def arm(row: Row) -> str:
    """``planner (stack)``."""
    return f"{row.get('planner')} ({emergence_stack(row)})"


def _arms(rows: Sequence[Row]) -> list[str]:
    names = {arm(r): str(r.get("planner")) for r in rows}
    return sorted(names, key=lambda a: (_ORDER.get(names[a], len(_ORDER)), a))


def _speed_class(row: Row) -> str:
    return f"<= {EMERGENCE_BOUND_MPS:g}" if within_bound(row) else f"> {EMERGENCE_BOUND_MPS:g}"


def _holds_with_fault(rows: Sequence[Row]) -> str:
    holds = sorted({float(r["hold_m"]) for r in rows if r.get("hold_m") is not None and float(r.get("at_fault_contacts") or 0) > 0})
    return ", ".join(f"{h:g}" for h in holds) or "none"


def emergence_tables(rows: Sequence[Row]) -> str:
    """The markdown body: one row per scene, arm and speed class, then the rule and its verdict."""
    header = ["scenario", "arm", "walker speed [m/s]", "episodes", "at-fault contacts", "episodes with one",
              "at-rest contacts", "other moving contacts", "wall contacts", "success / collision / stuck-or-timeout",
              "time to goal [s]", "exposure [s]", "released hidden / released", "holds with an at-fault contact [m]"]
    body = []
    scenes = [(str(k[0]), rs) for k, rs in group(rows, ["scenario"]).items()] + [("all", list(rows))]
    for scene, rs in scenes:
        for name in _arms(rs):
            mine = [r for r in rs if arm(r) == name]
            for cls, cell in group([{**r, "_class": _speed_class(r)} for r in mine], ["_class"]).items():
                outcomes = [three_way(r) for r in cell]
                body.append([
                    scene, name, str(cls[0]), str(len(cell)), str(_count(cell, "at_fault_contacts")),
                    str(sum(1 for r in cell if float(r.get("at_fault_contacts") or 0) > 0)),
                    str(_count(cell, "at_rest_contacts")), str(_count(cell, "other_moving_contacts")),
                    str(_count(cell, "collisions_wall")),
                    " / ".join(str(outcomes.count(o)) for o in ("success", "collision", "stuck-or-timeout")),
                    bootstrap_mean(time_to_goal(r) for r in cell).text(),
                    bootstrap_mean(r.get("exposure_s") for r in cell).text(),
                    f"{_count(cell, 'released_hidden')} / {_count(cell, 'released_walkers')}",
                    _holds_with_fault(cell) if scene != "all" else "",
                ])
    out = [_table(header, body)]
    out.append("Contacts are counted per episode and summed; time to goal over successful episodes only, "
               "exposure over all (docs/METRICS.md). Released hidden / released: walkers the robot's sensors "
               "did not see at their release, of those released (a hold the robot never came within releases "
               "nobody). Rows with walker speeds above the bound are reported apart and stay out of the verdict.")
    word, lines = emergence_verdict(rows)
    out.append(f"Rule (fixed before the runs): {EMERGENCE_RULE}")
    out.append("\n".join(lines))
    out.append(f"Verdict: **{word}**.")
    return "\n\n".join(out)
