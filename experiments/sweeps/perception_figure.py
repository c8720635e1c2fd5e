"""The perception figure (issue 33, item 5): peek on the lidar tracker that fails, against truth.

Arms: ``truth`` (the simulator's visible humans, today's path) and the tracker
at missed-detection rates ``figures.MISS_RATES`` (the other faults at their defaults:
0.05 false positives per scan, 0.05 m noise, 0.1 s latency), on hallway-50
and the occlusion scenes. The plot draws contacts and time to goal against
the missed-detection rate, truth as a dashed line; the summary tabulates them
and checks the rule fixed before the runs (``PERCEPTION_RULE``).

Contacts are ``at_fault_contacts`` (the robot's velocity toward the person at
least 0.1 m/s at contact, the fail-safe's definition) when the episodes record
it, else every human contact (``collisions_human``), and the summary says which.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from experiments.sweeps.stats import Row, bootstrap_mean, bootstrap_ratio, time_to_goal
from perception import FaultParams, parse_perception_spec

#: the default faults' missed-detection rate, the arm the rule judges
DEFAULT_MISS = FaultParams().miss_rate
#: time to goal with the tracker at most this times truth's (paired successes)
TIME_RATIO_MAX = 1.10
PERCEPTION_RULE = (
    "with the tracker at the default faults (10 % missed detections, 0.05 false positives per scan, "
    "0.05 m position noise, 0.1 s latency) instead of truth, peek (1) has 0 at-fault contacts over all "
    "scenes and (2) reaches the goal within 10 % of truth's time (paired successes, ratio of means <= 1.10)."
)


def miss_rate(row: Row) -> float | None:
    """The row's missed-detection rate, None for a truth row."""
    spec = row.get("perception")
    if not spec or spec == "truth":
        return None
    return float(parse_perception_spec(str(spec)).faults.miss_rate)


def contact_metric(rows: Sequence[Row]) -> str:
    """``at_fault_contacts`` when the rows record it, else ``collisions_human``."""
    return "at_fault_contacts" if any(r.get("at_fault_contacts") is not None for r in rows) else "collisions_human"


def _contacts(row: Row, name: str) -> float:
    value = row.get(name)
    return float(value) if value is not None and math.isfinite(float(value)) else math.nan


def _arm(row: Row) -> str:
    rate = miss_rate(row)
    return "truth" if rate is None else f"tracker miss {rate:g}"


def _arms(rows: Sequence[Row]) -> list[str]:
    rates = sorted({r for r in (miss_rate(row) for row in rows) if r is not None})
    return (["truth"] if any(miss_rate(r) is None for r in rows) else []) + [f"tracker miss {r:g}" for r in rates]


def _pairs(rows: Sequence[Row], arm: str) -> list[tuple[float, float]]:
    """(tracker, truth) time to goal of the cells (scenario, seed) where both succeeded."""
    truth = {(r.get("scenario"), r.get("seed")): time_to_goal(r) for r in rows if _arm(r) == "truth"}
    out = []
    for r in rows:
        if _arm(r) != arm:
            continue
        t, ref = time_to_goal(r), truth.get((r.get("scenario"), r.get("seed")), math.nan)
        if math.isfinite(t) and math.isfinite(ref):
            out.append((t, ref))
    return out


def summary(rows: Sequence[Row]) -> str:
    """Per scenario and arm: success, contacts, time to goal; the rule and its verdict."""
    name = contact_metric(rows)
    arms = _arms(rows)
    scenarios = sorted({str(r.get("scenario")) for r in rows})
    header = ["scenario", "arm", "success", name, "time to goal [s]"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for scenario in [*scenarios, "all"]:
        mine = [r for r in rows if scenario == "all" or r.get("scenario") == scenario]
        for arm in arms:
            rs = [r for r in mine if _arm(r) == arm]
            if not rs:
                continue
            cells = [bootstrap_mean(float(bool(r.get("success"))) for r in rs).text(),
                     bootstrap_mean(_contacts(r, name) for r in rs).text(),
                     bootstrap_mean(time_to_goal(r) for r in rs).text()]
            lines.append("| " + " | ".join([scenario, arm, *cells]) + " |")
    out = ["\n".join(lines)]
    if name != "at_fault_contacts":
        out.append("At-fault contacts are not recorded by these episodes (the fail-safe's metric): "
                   "every human contact is counted instead, an upper bound.")
    default = f"tracker miss {DEFAULT_MISS:g}"
    checks: list[bool | None] = []
    verdict = []
    tracked = [r for r in rows if _arm(r) == default]
    if not tracked:
        checks.append(None)
        verdict.append(f"- (1) contacts: **not measured** (no {default} arm).")
    else:
        total = float(np.nansum([_contacts(r, name) for r in tracked]))
        checks.append(total == 0.0)
        verdict.append(f"- (1) {name} with the tracker at the defaults: {total:g} over {len(tracked)} episodes "
                       f"(0 required): **{'holds' if total == 0.0 else 'fails'}**.")
    pairs = _pairs(rows, default)
    if not pairs:
        checks.append(None)
        verdict.append("- (2) time to goal vs truth: **not measured** (no cell where both succeeded).")
    else:
        ratio = bootstrap_ratio([a for a, _ in pairs], [b for _, b in pairs], paired=True)
        ok = ratio.value <= TIME_RATIO_MAX
        checks.append(ok)
        verdict.append(f"- (2) time to goal tracker / truth over {len(pairs)} paired successes: {ratio.text(3)} "
                       f"(<= {TIME_RATIO_MAX:g}): **{'holds' if ok else 'fails'}**.")
    word = "fails" if any(c is False for c in checks) else ("not measured" if None in checks else "holds")
    out.append(f"Rule (fixed before the runs): {PERCEPTION_RULE}")
    out.append("\n".join(verdict))
    out.append(f"Verdict: **{word}**.")
    return "\n\n".join(out)


def plot(rows: Sequence[Row], path: Path) -> None:
    """Contacts and time to goal against the missed-detection rate, a line per scenario; truth dashed."""
    name = contact_metric(rows)
    rates = sorted({r for r in (miss_rate(row) for row in rows) if r is not None})
    scenarios = sorted({str(r.get("scenario")) for r in rows})
    fig = Figure(figsize=(10.0, 3.8))
    panels = ((f"{name} / episode", lambda r: _contacts(r, name)), ("time to goal [s]", time_to_goal))
    for j, (label, value) in enumerate(panels):
        ax = fig.add_subplot(1, 2, j + 1)
        for k, scenario in enumerate(scenarios):
            colour = f"C{k}"
            mine = [r for r in rows if r.get("scenario") == scenario]
            means = [bootstrap_mean(value(r) for r in mine if miss_rate(r) == rate).value for rate in rates]
            ax.plot(rates, means, marker="o", color=colour, label=scenario)
            truth = bootstrap_mean(value(r) for r in mine if miss_rate(r) is None)
            if truth.n:
                ax.axhline(truth.value, color=colour, linestyle="--", linewidth=0.8)
        ax.set_xlabel("missed-detection rate")
        ax.set_title(f"{label} (dashed: truth)", fontsize=9)
        ax.grid(alpha=0.3)
        if j == 0:
            # counts: from 0, and a readable scale when every mean is 0
            ax.set_ylim(bottom=0.0, top=max(1.0, ax.get_ylim()[1]))
            ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
