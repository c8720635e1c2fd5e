"""What each hidden-speed bound costs: the report of ``summary.R6_BOUND_SWEEP_RULE``.

The occlusion figure's rows of peek as shipped, one sweep per ``--hidden-speed-bound``,
and of blind raw on the same cases go in together; out come, per bound, the outcomes,
the at-fault contacts split by the case's walker speed against the bound, the wall
contacts and the price of safety (paired over blind raw, pooled and per scene), and a
figure of the price against the bound::

    python -m experiments.sweeps.bound_summary RAW SHIPPED_B [SHIPPED_B ...] [--plot FILE.png]

Each argument is a sweep's CSV or its episode store (``OUT/episodes``). Shipped rows without
``hidden_speed_bound_mps`` ran at the default bound, ``failsafe_summary.BOUND_MPS``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from experiments.sweeps.failsafe_summary import BOUND_MPS, Case, paired_time_ratio, read_any
from experiments.sweeps.measures import emergence_stack, three_way
from experiments.sweeps.stats import Interval, Row
from experiments.sweeps.summary import R6_BOUND_SWEEP_RULE


def bound_of(row: Row) -> float:
    """The hidden-speed bound a shipped row ran with [m/s]."""
    value = row.get("hidden_speed_bound_mps")
    return BOUND_MPS if value in (None, "") else float(str(value))


def _case(row: Row) -> Case:
    return str(row["scenario"]), float(row.get("human_speed_mps") or 0.0), int(float(row["seed"]))


def _count(rows: Sequence[Row], name: str) -> int:
    return int(sum(float(r.get(name) or 0) for r in rows))


@dataclass(frozen=True)
class BoundLine:
    """One bound's figures.

    Attributes:
        bound_mps: the hidden-speed bound [m/s].
        cases: peek-as-shipped episodes.
        outcomes: success, collision, stuck or timeout counts.
        fault_within: at-fault contacts in cases whose walker speed is at most the bound.
        fault_over: at-fault contacts in cases whose walker speed is above it.
        walls: wall contacts.
        price: pooled price of safety over blind raw (paired bootstrap).
        scenes: the price per scene.
    """

    bound_mps: float
    cases: int
    outcomes: tuple[int, int, int]
    fault_within: int
    fault_over: int
    walls: int
    price: Interval
    scenes: dict[str, Interval]


def bound_lines(rows: Sequence[Row]) -> list[BoundLine]:
    """Per bound, ascending: the figures of peek as shipped against blind raw on the same cases."""
    rows = [r for r in rows if not r.get("error")]
    raw = {_case(r): r for r in rows if r.get("planner") == "blind" and emergence_stack(r) == "raw"}
    shipped = [r for r in rows if r.get("planner") == "peek" and emergence_stack(r) == "shipped"]
    out = []
    for bound in sorted({bound_of(r) for r in shipped}):
        group = [r for r in shipped if abs(bound_of(r) - bound) < 1e-9]
        arm = {_case(r): r for r in group}
        ways = [three_way(r) for r in group]
        within = [r for r in group if float(r.get("human_speed_mps") or 0.0) <= bound + 1e-9]
        over = [r for r in group if float(r.get("human_speed_mps") or 0.0) > bound + 1e-9]
        scenes = sorted({c[0] for c in arm})
        out.append(BoundLine(
            bound_mps=bound,
            cases=len(group),
            outcomes=(ways.count("success"), ways.count("collision"), ways.count("stuck-or-timeout")),
            fault_within=_count(within, "at_fault_contacts"),
            fault_over=_count(over, "at_fault_contacts"),
            walls=_count(group, "collisions_wall"),
            price=paired_time_ratio(arm, raw),
            scenes={s: paired_time_ratio(arm, raw, s) for s in scenes},
        ))
    return out


def _fmt(iv: Interval) -> str:
    if math.isnan(iv.value):
        return f"n/a ({iv.n})"
    if math.isnan(iv.lo):
        return f"{iv.value:.3f} ({iv.n})"
    return f"{iv.value:.3f} [{iv.lo:.3f}, {iv.hi:.3f}] ({iv.n})"


def render(lines: Sequence[BoundLine]) -> str:
    """The markdown report: the rule, one table row per bound, the per-scene prices."""
    scenes = sorted({s for line in lines for s in line.scenes})
    out = [f"Rule (fixed before the runs): {R6_BOUND_SWEEP_RULE}", "",
           "| bound [m/s] | cases | success | collision | stuck or timeout | at-fault, walkers <= bound "
           "| at-fault, walkers > bound | wall | price of safety, pooled (pairs) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for line in lines:
        s, c, t = line.outcomes
        out.append(f"| {line.bound_mps:g} | {line.cases} | {s} | {c} | {t} | {line.fault_within} | "
                   f"{line.fault_over} | {line.walls} | {_fmt(line.price)} |")
    out += ["", "| bound [m/s] | " + " | ".join(scenes) + " |", "|---|" + "---|" * len(scenes)]
    for line in lines:
        cells = [_fmt(line.scenes[s]) if s in line.scenes else "-" for s in scenes]
        out.append(f"| {line.bound_mps:g} | " + " | ".join(cells) + " |")
    out.append("")
    out.append("Walker speeds are the cases' nominal speeds; each walker's own speed spreads about it "
               "(docs/SIMULATOR.md), capped at the walker speed limit.")
    return "\n".join(out) + "\n"


def plot(lines: Sequence[BoundLine], path: Path) -> None:
    """The price of safety against the bound: pooled with its interval, and each scene."""
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    bounds = [line.bound_mps for line in lines]
    for scene in sorted({s for line in lines for s in line.scenes}):
        pts = [(line.bound_mps, line.scenes[scene].value) for line in lines if scene in line.scenes]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=".", linewidth=1, alpha=0.7, label=scene)
    values = [line.price.value for line in lines]
    lo = [v - line.price.lo if not math.isnan(line.price.lo) else 0.0 for v, line in zip(values, lines, strict=True)]
    hi = [line.price.hi - v if not math.isnan(line.price.hi) else 0.0 for v, line in zip(values, lines, strict=True)]
    ax.errorbar(bounds, values, yerr=[lo, hi], color="black", marker="o", linewidth=2, capsize=4, label="pooled")
    ax.axhline(1.25, color="grey", linestyle="--", linewidth=1, label="goal 1.25")
    ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel("hidden-speed bound [m/s]")
    ax.set_ylabel("time to goal, peek shipped / blind raw")
    ax.set_title("What each hidden-speed bound costs (R6 scenes)")
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=120)


def main(argv: Sequence[str]) -> int:
    args = list(argv)
    target: Path | None = None
    if "--plot" in args:
        i = args.index("--plot")
        target = Path(args[i + 1])
        del args[i:i + 2]
    if not args:
        print(__doc__, file=sys.stderr)
        return 2
    lines = bound_lines(read_any(args))
    print(render(lines), end="")
    if target is not None:
        plot(lines, target)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
