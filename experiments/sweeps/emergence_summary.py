"""The emergence figure's summary (issue 30): contacts and outcomes per scene, arm and walker-speed class.

Rows are split by walker speed into those at most the hidden-speed bound
(judged by ``EMERGENCE_RULE``) and faster ones (reported apart). An
arm is the planner with its stack (``shipped``: planner and governor, ``raw``:
the planner alone; rows without the key are raw). Outcomes are given in the
three-way form success / collision / stuck-or-timeout.
"""

from __future__ import annotations

from collections.abc import Sequence

from experiments.sweeps.figures import EMERGENCE_BOUND_MPS
from experiments.sweeps.measures import (
    emergence_stack,
    markdown_table,
    three_way,
    total,
    within_bound,
)
from experiments.sweeps.stats import Row, bootstrap_mean, group, time_to_goal

#: The emergence figure's rule, fixed before any emergence run (issue 30, item 7).
EMERGENCE_RULE = (
    "over every emergence episode whose walker speed is at most the hidden-speed bound (1.5 m/s): (1) peek as "
    "shipped has 0 at-fault contacts (a contact whose first step had the robot moving towards the person at "
    ">= 0.1 m/s, docs/METRICS.md); (2) peek as shipped has 0 wall contacts; (3) blind raw (the planner alone, "
    "no fail-safe) has at least one at-fault contact there, so the scenes bite. Contacts with walkers faster "
    "than the bound are counted and reported apart and do not enter the verdict. Episodes without a `stack` "
    "key ran the planner alone and count as raw. Agrees when all three hold; disagrees when (1) or (2) fails; "
    "not measured when an arm is missing or (3) fails (scenes that catch nobody prove nothing)."
)


def emergence_verdict(rows: Sequence[Row]) -> tuple[str, list[str]]:
    """The emergence figure's verdict word and one line per part of ``EMERGENCE_RULE``."""
    judged = [r for r in rows if within_bound(r)]
    peek = [r for r in judged if r.get("planner") == "peek" and emergence_stack(r) == "shipped"]
    blind = [r for r in judged if r.get("planner") == "blind" and emergence_stack(r) == "raw"]
    parts: list[bool | None] = []
    lines: list[str] = []
    if not peek:
        parts += [None, None]
        lines.append("- (1) at-fault contacts of peek as shipped: **not measured** (no peek episode of the shipped "
                     "stack at walker speeds up to the bound).")
        lines.append("- (2) wall contacts of peek as shipped: **not measured** (likewise).")
    else:
        fault, walls = int(total(peek, "at_fault_contacts")), int(total(peek, "collisions_wall"))
        parts += [fault == 0, walls == 0]
        lines.append(f"- (1) at-fault contacts of peek as shipped over {len(peek)} episodes: {fault} (0 needed): "
                     f"**{'holds' if fault == 0 else 'fails'}**.")
        lines.append(f"- (2) wall contacts of peek as shipped: {walls} (0 needed): "
                     f"**{'holds' if walls == 0 else 'fails'}**.")
    if not blind:
        parts.append(None)
        lines.append("- (3) the scenes bite: **not measured** (no blind raw episode at walker speeds up to the bound).")
    else:
        fault = int(total(blind, "at_fault_contacts"))
        parts.append(True if fault > 0 else None)
        lines.append(f"- (3) at-fault contacts of blind raw over {len(blind)} episodes: {fault} (> 0 needed): "
                     f"**{'holds' if fault > 0 else 'fails (not measured)'}**.")
    word = "disagrees" if False in parts[:2] else ("not measured" if None in parts else "agrees")
    return word, lines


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
                    scene, name, str(cls[0]), str(len(cell)), str(int(total(cell, "at_fault_contacts"))),
                    str(sum(1 for r in cell if float(r.get("at_fault_contacts") or 0) > 0)),
                    str(int(total(cell, "at_rest_contacts"))), str(int(total(cell, "other_moving_contacts"))),
                    str(int(total(cell, "collisions_wall"))),
                    " / ".join(str(outcomes.count(o)) for o in ("success", "collision", "stuck-or-timeout")),
                    bootstrap_mean(time_to_goal(r) for r in cell).text(),
                    bootstrap_mean(r.get("exposure_s") for r in cell).text(),
                    f"{int(total(cell, 'released_hidden'))} / {int(total(cell, 'released_walkers'))}",
                    _holds_with_fault(cell) if scene != "all" else "",
                ])
    out = [markdown_table(header, body)]
    out.append("Contacts are counted per episode and summed; time to goal over successful episodes only, "
               "exposure over all (docs/METRICS.md). Released hidden / released: walkers the robot's sensors "
               "did not see at their release, of those released (a hold the robot never came within releases "
               "nobody). Rows with walker speeds above the bound are reported apart and stay out of the verdict.")
    word, lines = emergence_verdict(rows)
    out.append(f"Rule (fixed before the runs): {EMERGENCE_RULE}")
    out.append("\n".join(lines))
    out.append(f"Verdict: **{word}**.")
    return "\n\n".join(out)
