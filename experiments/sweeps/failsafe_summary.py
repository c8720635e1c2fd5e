"""R6 under the fail-safe: the verdict of ``summary.R6_FAILSAFE_RULE`` from the rows of both stacks.

The occlusion figure's rows of the shipped stack (peek, nopeek, blind) and of
the raw one (blind) go in together, each run with ``--walker-speed-limit``;
out come the counts of parts (1)-(3), the paired price of safety (4), pooled
and per scene, the hypothesis of part (5) and the three-way outcomes::

    python -m experiments.sweeps.failsafe_summary SHIPPED.csv RAW.csv [> REPORT]

A folder in place of a CSV is read as a sweep's episode store (``OUT/episodes``,
one JSON file per episode), so a sweep still under way can be looked at.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments.sweeps.measures import emergence_stack, three_way
from experiments.sweeps.stats import Interval, Row, bootstrap_ratio, time_to_goal
from experiments.sweeps.summary import R6_FAILSAFE_RULE

#: the hidden-speed bound the rule's walkers keep within [m/s]
BOUND_MPS = 1.5
#: the price-of-safety goal, pooled (peek as shipped over blind raw)
PRICE_GOAL = 1.25
#: cases (speed, seed) the rule needs per scene
MIN_CASES = 100

Case = tuple[str, float, int]


def _case(row: Row) -> Case:
    return str(row["scenario"]), float(row.get("human_speed_mps") or 0.0), int(float(row["seed"]))


def _arm(rows: Sequence[Row], planner: str, stack: str) -> dict[Case, Row]:
    """The rows of one arm, by case (scene, walker speed, seed)."""
    return {_case(r): r for r in rows if r.get("planner") == planner and emergence_stack(r) == stack}


def _count(rows: Sequence[Row], name: str) -> int:
    return int(sum(float(r.get(name) or 0) for r in rows))


def _limited(row: Row) -> bool:
    value = row.get("walker_speed_limit_mps")
    return value not in (None, "") and float(value) <= BOUND_MPS + 1e-9


def paired_time_ratio(a: dict[Case, Row], b: dict[Case, Row], scene: str | None = None) -> Interval:
    """mean time to goal of ``a`` over ``b``'s, over the cases both reached the goal (paired bootstrap)."""
    cases = sorted(c for c in a.keys() & b.keys() if scene is None or c[0] == scene)
    num = [time_to_goal(a[c]) for c in cases]
    den = [time_to_goal(b[c]) for c in cases]
    return bootstrap_ratio(num, den, paired=True)


def _fmt(iv: Interval) -> str:
    if math.isnan(iv.value):
        return f"n/a ({iv.n} pairs)"
    return f"{iv.value:.3f} [{iv.lo:.3f}, {iv.hi:.3f}] ({iv.n} pairs)"


def verdict(rows: Sequence[Row]) -> tuple[str, list[str]]:
    """The rule's verdict word and one line per part; rows without the walker limit are left out."""
    rows = [r for r in rows if _limited(r) and not r.get("error")]
    peek, blind_raw = _arm(rows, "peek", "shipped"), _arm(rows, "blind", "raw")
    scenes = sorted({c[0] for c in peek} | {c[0] for c in blind_raw})
    parts: list[bool | None] = []
    lines = [f"Rule (fixed before the runs): {R6_FAILSAFE_RULE}"]
    short = [s for s in scenes if sum(c[0] == s for c in peek) < MIN_CASES]
    if short:
        lines.append(f"- Cases per scene below {MIN_CASES} for peek as shipped in: {', '.join(short)} "
                     "(a reduced run: the verdict is given on what ran).")
    if not peek:
        parts += [None, None]
        lines.append("- (1), (2): **not measured** (no peek episode of the shipped stack).")
    else:
        fault, walls = _count(list(peek.values()), "at_fault_contacts"), _count(list(peek.values()), "collisions_wall")
        parts += [fault == 0, walls == 0]
        lines.append(f"- (1) at-fault contacts of peek as shipped over {len(peek)} episodes: {fault} (0 needed): "
                     f"**{'holds' if fault == 0 else 'fails'}**.")
        lines.append(f"- (2) wall contacts of peek as shipped: {walls} (0 needed): "
                     f"**{'holds' if walls == 0 else 'fails'}**.")
    if not blind_raw:
        parts.append(None)
        lines.append("- (3) the scenes bite: **not measured** (no blind raw episode).")
    else:
        fault = _count(list(blind_raw.values()), "at_fault_contacts")
        parts.append(True if fault > 0 else None)
        lines.append(f"- (3) at-fault contacts of blind raw over {len(blind_raw)} episodes: {fault} (> 0 needed): "
                     f"**{'holds' if fault > 0 else 'fails (not measured)'}**.")
    if peek and blind_raw:
        pooled = paired_time_ratio(peek, blind_raw)
        ok = None if math.isnan(pooled.value) else pooled.value <= PRICE_GOAL
        parts.append(ok)
        word = "not measured" if ok is None else ("holds" if ok else "fails")
        lines.append(f"- (4) price of safety, peek as shipped / blind raw, pooled: {_fmt(pooled)} "
                     f"(<= {PRICE_GOAL:g} needed): **{word}**.")
        for scene in scenes:
            lines.append(f"  - {scene}: {_fmt(paired_time_ratio(peek, blind_raw, scene))}")
    else:
        parts.append(None)
        lines.append("- (4) price of safety: **not measured** (an arm is missing).")
    for other in ("blind", "nopeek"):
        arm = _arm(rows, other, "shipped")
        if not peek or not arm:
            lines.append(f"- (5) peek / {other}, both shipped: not measured (no {other} shipped episodes).")
            continue
        pooled = paired_time_ratio(peek, arm)
        pays = not math.isnan(pooled.hi) and pooled.hi < 1.0
        lines.append(f"- (5) peek / {other}, both shipped, pooled: {_fmt(pooled)}: looking "
                     f"{'pays' if pays else 'is not shown to pay'} against {other}.")
    word = "disagrees" if False in (parts[0], parts[1], parts[3]) else ("not measured" if None in parts else "agrees")
    return word, lines


def outcomes_table(rows: Sequence[Row]) -> str:
    """Three-way outcomes (success / collision / stuck-or-timeout) per scene and arm, and the contacts."""
    rows = [r for r in rows if _limited(r) and not r.get("error")]
    arms = sorted({(str(r["planner"]), emergence_stack(r)) for r in rows})
    scenes = sorted({str(r["scenario"]) for r in rows})
    out = ["| scene | arm | cases | success | collision | stuck or timeout | at-fault contacts | wall contacts "
           "| at-rest contacts |", "|---|---|---|---|---|---|---|---|---|"]
    for scene in scenes:
        for planner, stack in arms:
            group = [r for r in rows if r["scenario"] == scene and r["planner"] == planner
                     and emergence_stack(r) == stack]
            if not group:
                continue
            ways = [three_way(r) for r in group]
            out.append(f"| {scene} | {planner} {stack} | {len(group)} | {ways.count('success')} | "
                       f"{ways.count('collision')} | {ways.count('stuck-or-timeout')} | "
                       f"{_count(group, 'at_fault_contacts')} | {_count(group, 'collisions_wall')} | "
                       f"{_count(group, 'at_rest_contacts')} |")
    return "\n".join(out)


def render(rows: Sequence[Row]) -> str:
    """The markdown report: verdict, its parts, the outcomes table."""
    word, lines = verdict(rows)
    return "\n".join([f"Verdict: **{word}**.", "", *lines, "", outcomes_table(rows), ""])


def _typed(text: str) -> object:
    """A CSV cell back as the sweep wrote it: ``""`` None, ``True``/``False`` a bool, a number a float."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_rows(paths: Sequence[Path]) -> list[Row]:
    """The rows of the sweeps' CSV files, in order, their cells typed (``_typed``)."""
    rows: list[Row] = []
    for path in paths:
        with path.open(newline="") as handle:
            rows.extend({k: _typed(v) for k, v in row.items()} for row in csv.DictReader(handle))
    return rows


def read_store(folder: Path) -> list[Row]:
    """The rows of a sweep's episode store (``OUT/episodes/*.json``): config and metrics, flat."""
    rows: list[Row] = []
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text())
        rows.append({**data.get("config", {}), **data.get("metrics", {}), "error": data.get("error", "")})
    return rows


def read_any(args: Sequence[str]) -> list[Row]:
    """The rows of each argument: a sweep's CSV file, or a folder read as its episode store."""
    rows: list[Row] = []
    for arg in args:
        path = Path(arg)
        rows += read_store(path) if path.is_dir() else read_rows([path])
    return rows


def main(argv: Sequence[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    print(render(read_any(argv)), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
