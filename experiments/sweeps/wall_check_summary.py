"""The exact wall check against the code before it: the verdict of ``summary.R6_WALL_CHECK_RULE``.

Rows of peek as shipped from the new code and from the old one on the same cases (R6's
occlusion scenes with ``--walker-speed-limit``) go in as two sets; out come the wall and
at-fault contacts of each, the three-way outcomes per scene and the paired time ratio, new
over old::

    python -m experiments.sweeps.wall_check_summary NEW OLD [> REPORT]

Each of NEW and OLD is a sweep's CSV file or its episode store (``OUT/episodes``); several
of either are joined with commas.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments.sweeps.failsafe_summary import (
    _arm,
    _count,
    _fmt,
    _limited,
    paired_time_ratio,
    read_rows,
    read_store,
)
from experiments.sweeps.measures import three_way
from experiments.sweeps.stats import Row
from experiments.sweeps.summary import R6_WALL_CHECK_RULE

#: a pooled ratio, new over old, above this is called a cost of the check
COST_RATIO = 1.05


def _peek(rows: Sequence[Row]) -> dict[tuple[str, float, int], Row]:
    return _arm([r for r in rows if _limited(r) and not r.get("error")], "peek", "shipped")


def verdict(new_rows: Sequence[Row], old_rows: Sequence[Row]) -> tuple[str, list[str]]:
    """The rule's word and one line per part (rows without the walker limit are left out)."""
    new, old = _peek(new_rows), _peek(old_rows)
    lines = [f"Rule (fixed before the runs): {R6_WALL_CHECK_RULE}"]
    if not new:
        return "not measured", [*lines, "- no peek episode of the shipped stack with the new check."]
    walls, fault = _count(list(new.values()), "collisions_wall"), _count(list(new.values()), "at_fault_contacts")
    old_walls = _count(list(old.values()), "collisions_wall")
    old_fault = _count(list(old.values()), "at_fault_contacts")
    lines.append(f"- (1) wall contacts of peek as shipped, new check, over {len(new)} episodes: {walls} (0 needed): "
                 f"**{'holds' if walls == 0 else 'fails'}**; old code: {old_walls} over {len(old)}.")
    lines.append(f"- (2) at-fault contacts, new check: {fault} (0 needed): **{'holds' if fault == 0 else 'fails'}**; "
                 f"old code: {old_fault}.")
    if old:
        pooled = paired_time_ratio(new, old)
        cost = not math.isnan(pooled.value) and pooled.value > COST_RATIO
        lines.append(f"- (4) time to goal, new / old, pooled: {_fmt(pooled)}"
                     f"{' (a cost of the check)' if cost else ''}.")
        for scene in sorted({c[0] for c in new} & {c[0] for c in old}):
            lines.append(f"  - {scene}: {_fmt(paired_time_ratio(new, old, scene))}")
    else:
        lines.append("- (4) time to goal, new / old: not measured (no old-code episodes).")
    return ("agrees" if walls == 0 and fault == 0 else "disagrees"), lines


def outcomes_table(new_rows: Sequence[Row], old_rows: Sequence[Row]) -> str:
    """Three-way outcomes and contacts per scene, new check and old code (part 3)."""
    out = ["| scene | code | cases | success | collision | stuck or timeout | at-fault contacts | wall contacts |",
           "|---|---|---|---|---|---|---|---|"]
    arms = (("new check", _peek(new_rows)), ("old code", _peek(old_rows)))
    for scene in sorted({c[0] for _, arm in arms for c in arm}):
        for name, arm in arms:
            group = [r for c, r in sorted(arm.items()) if c[0] == scene]
            if not group:
                continue
            ways = [three_way(r) for r in group]
            out.append(f"| {scene} | {name} | {len(group)} | {ways.count('success')} | {ways.count('collision')} | "
                       f"{ways.count('stuck-or-timeout')} | {_count(group, 'at_fault_contacts')} | "
                       f"{_count(group, 'collisions_wall')} |")
    return "\n".join(out)


def render(new_rows: Sequence[Row], old_rows: Sequence[Row]) -> str:
    """The markdown report: verdict, its parts, the outcomes table."""
    word, lines = verdict(new_rows, old_rows)
    return "\n".join([f"Verdict: **{word}**.", "", *lines, "", outcomes_table(new_rows, old_rows), ""])


def _read(arg: str) -> list[Row]:
    rows: list[Row] = []
    for part in arg.split(","):
        path = Path(part)
        rows += read_store(path) if path.is_dir() else read_rows([path])
    return rows


def main(argv: Sequence[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    print(render(_read(argv[0]), _read(argv[1])), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
