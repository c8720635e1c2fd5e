"""Matplotlib figures in the form of the paper's result plots (Agg, no display).

Each ``*_figure`` function takes the sweep rows of one figure and returns it;
``plot_*`` writes it as a PNG. Figures are built with
``matplotlib.figure.Figure`` directly (no pyplot state, constrained layout),
so they render headless in any process. Means are over seeds with a
one-standard-deviation band; single episodes are drawn as dots where the
spread matters (R1). Legends sit outside the axes, above the panels
(``_legend``), so they never hide data: with seven planners' bars in a
panel there is no empty corner to put one in.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", Figs. of §V-§VI.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from experiments.sweeps.measures import (
    emergence_stack,
    exploration_ratio,
    occlusion_columns,
    within_bound,
)
from experiments.sweeps.stats import Row, bootstrap_mean, collided, group, spread, time_to_goal

MANEUVERS = ("CRUISE", "FOLLOW", "PEEK", "PASS", "MERGE", "STOP")
COLOURS = {
    "peek": "tab:blue",
    "nopeek": "tab:orange",
    "blind": "tab:brown",
    "peek-frontier": "tab:cyan",
    "distilled": "tab:olive",
    "cadrl": "tab:green",
    "psmm": "tab:red",
    "hateb": "tab:purple",
    "follow": "tab:gray",
}


PLANNER_ORDER = ("peek", "nopeek", "blind", "peek-frontier", "distilled", "cadrl", "psmm", "hateb", "follow")


def _by_planner(rows: Sequence[Row]) -> list[tuple[str, list[Row]]]:
    """Rows per planner, peek first, then the baselines in the paper's order."""
    groups = {str(k[0]): rs for k, rs in group(rows, ["planner"]).items()}
    rank = {name: i for i, name in enumerate(PLANNER_ORDER)}
    return sorted(groups.items(), key=lambda item: (rank.get(item[0], len(rank)), item[0]))


def _scenarios(rows: Sequence[Row]) -> list[str]:
    """Scenario names in natural order (hallway-25 before hallway-100)."""

    def key(name: str) -> tuple[str, int]:
        head, _, tail = name.rpartition("-")
        return (head, int(tail)) if tail.isdigit() else (name, 0)

    return sorted({str(r.get("scenario")) for r in rows}, key=key)


def _figure(width: float, height: float) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


def _legend(fig: Figure, fontsize: float = 8, ncol: int = 6) -> None:
    """One legend for the whole figure, above its panels (outside every axes), each label once."""
    entries: dict[str, Artist] = {}
    for ax in fig.axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if not label.startswith("_"):
                entries.setdefault(label, handle)
    if entries:
        fig.legend(list(entries.values()), list(entries), loc="outside upper center", fontsize=fontsize,
                   ncol=min(ncol, len(entries)), frameon=False)


def _save(fig: Figure, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def _line_with_band(
    ax: Axes, xs: Sequence[float], groups: Sequence[Sequence[float]], label: str, colour: str | None = None
) -> None:
    means = np.array([np.nanmean(g) if np.isfinite(g).any() else np.nan for g in map(np.asarray, groups)])
    stds = np.array([np.nanstd(g) if np.isfinite(g).any() else np.nan for g in map(np.asarray, groups)])
    colour = colour or COLOURS.get(label)
    ax.plot(xs, means, marker="o", ms=3, label=label, color=colour)
    ax.fill_between(xs, means - stds, means + stds, alpha=0.2, color=colour)


def laned_figure(rows: Sequence[Row], title: str) -> Figure:
    """R1 in two panels sharing the log ratio axis: average speed above, crash rate below.

    Top: the mean ± std of collision-free episodes (the curve the verdict
    judges), each collision-free episode as a dot, and each episode that
    ended in a collision as a red cross at its average speed up to the crash.
    Bottom: the share of episodes that collided at each ratio
    (``stats.collided``, the same count for every planner), so no crash is
    dropped from the figure. The blind arm (c3 = 0, an infinite ratio) is a
    dashed horizontal reference in both panels.
    """
    fig = _figure(6, 5.5)
    ax = fig.add_subplot(2, 1, 1)
    rate_ax = fig.add_subplot(2, 1, 2, sharex=ax)
    blind = [r for r in rows if r.get("planner") == "blind"]
    rows = [r for r in rows if r.get("planner") in (None, "peek")]
    by_ratio = group([{**r, "ratio": exploration_ratio(r)} for r in rows], ["ratio"])
    xs = [key[0] for key in by_ratio]
    values = [[float(r.get("avg_speed") or np.nan) for r in rs if not collided(r)] for rs in by_ratio.values()]
    crashed = [[float(r.get("avg_speed") or np.nan) for r in rs if collided(r)] for rs in by_ratio.values()]
    for x, vs, cs in zip(xs, values, crashed, strict=True):
        ax.scatter([x] * len(vs), vs, s=10, color="k", alpha=0.4)
        ax.scatter([x] * len(cs), cs, s=25, color="tab:red", marker="x")
    if xs:
        _line_with_band(ax, xs, values, "peek")
    rates = [len(cs) / (len(cs) + len(vs)) for vs, cs in zip(values, crashed, strict=True)]
    rate_ax.plot(xs, rates, marker="o", ms=3, color="tab:red")
    if blind:
        free = spread([r for r in blind if not collided(r)], "avg_speed")
        if free.n:
            ax.axhline(free.mean, color=COLOURS["blind"], ls="--", lw=1.0, label="blind (c3 = 0)")
        rate_ax.axhline(sum(collided(r) for r in blind) / len(blind), color=COLOURS["blind"], ls="--", lw=1.0)
    ax.set_xscale("log")
    ax.set_ylabel("average speed [m/s]")
    ax.set_title(title)
    rate_ax.set_ylabel("collision rate")
    rate_ax.set_ylim(-0.05, 1.05)
    rate_ax.set_xlabel("exploration ratio 1/(c1 c3)")
    _legend(fig)
    for axis in (ax, rate_ax):
        axis.grid(alpha=0.3)
    return fig


def plot_laned(rows: Sequence[Row], path: Path, title: str) -> None:
    """R1: ``laned_figure`` written as a PNG."""
    _save(laned_figure(rows, title), path)


def plot_length(rows: Sequence[Row], path: Path) -> None:
    """R2: ``length_figure`` written as a PNG."""
    _save(length_figure(rows), path)


def length_figure(rows: Sequence[Row]) -> Figure:
    """R2: time to goal vs walker speed, one panel per hallway length, line per planner."""
    scenarios = _scenarios(rows)
    fig = _figure(4.2 * max(1, len(scenarios)), 6.5)
    for i, scenario in enumerate(scenarios):
        top = fig.add_subplot(2, len(scenarios), i + 1)
        bottom = fig.add_subplot(2, len(scenarios), len(scenarios) + i + 1)
        mine = [r for r in rows if r.get("scenario") == scenario]
        for planner, prow in _by_planner(mine):
            by_speed = group(prow, ["human_speed_mps"])
            xs = [k[0] for k in by_speed]
            _line_with_band(top, xs, [[time_to_goal(r) for r in rs] for rs in by_speed.values()], planner)
            success = [np.mean([bool(r.get("success")) for r in rs]) for rs in by_speed.values()]
            bottom.plot(xs, success, marker="o", ms=3, label=planner, color=COLOURS.get(planner))
        top.set_title(f"{scenario}")
        top.set_ylabel("time to goal [s] (successful runs)")
        bottom.set_ylabel("success rate")
        bottom.set_ylim(-0.05, 1.05)
        bottom.set_xlabel("human speed [m/s]")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    _legend(fig)
    return fig


def plot_social(rows: Sequence[Row], path: Path) -> None:
    """R3: ``social_figure`` written as a PNG."""
    _save(social_figure(rows), path)


def social_figure(rows: Sequence[Row]) -> Figure:
    """R3: mean human path changes and personal-space violations per planner and length."""
    fig = _figure(10, 4)
    scenarios = _scenarios(rows)
    planners = [name for name, _ in _by_planner(rows)]
    width = 0.8 / max(1, len(planners))
    for j, (metric, label) in enumerate(
        (("human_path_changes", "human path changes / episode"),
         ("personal_space_violations", "personal-space entries / episode"))
    ):
        ax = fig.add_subplot(1, 2, j + 1)
        for p, planner in enumerate(planners):
            stats = [spread([r for r in rows if r.get("scenario") == s and r.get("planner") == planner], metric)
                     for s in scenarios]
            xs = np.arange(len(scenarios)) + (p - (len(planners) - 1) / 2) * width
            ax.bar(xs, [s.mean for s in stats], width, yerr=[s.std for s in stats], label=planner,
                   color=COLOURS.get(planner), capsize=2)
        ax.set_xticks(np.arange(len(scenarios)), scenarios)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    _legend(fig)
    return fig


def plot_speed(rows: Sequence[Row], path: Path) -> None:
    """R4: ``speed_figure`` written as a PNG."""
    _save(speed_figure(rows), path)


def speed_figure(rows: Sequence[Row]) -> Figure:
    """R4: average speed, time to goal and rear-end dodges vs walker speed, peek on vs off."""
    fig = _figure(12, 3.8)
    panels = (
        ("average speed [m/s]", lambda r: float(r.get("avg_speed") or np.nan)),
        ("time to goal [s] (successful runs)", time_to_goal),
        ("rear-end-panic dodges / episode", lambda r: float(r.get("rear_dodges") or 0.0)),
    )
    for j, (label, value) in enumerate(panels):
        ax = fig.add_subplot(1, 3, j + 1)
        for planner, prow in _by_planner(rows):
            by_speed = group(prow, ["human_speed_mps"])
            _line_with_band(ax, [k[0] for k in by_speed], [[value(r) for r in rs] for rs in by_speed.values()],
                            planner)
        ax.axvline(1.25, color="k", ls=":", lw=0.8)
        ax.set_xlabel("human speed [m/s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    _legend(fig)
    return fig


def _timeline(text: object) -> list[tuple[str, float, float]]:
    """``(label, start, duration)`` segments of a ``maneuver_timeline`` string."""
    segments, start = [], 0.0
    for part in str(text or "").split():
        label, _, seconds = part.partition(":")
        try:
            duration = float(seconds)
        except ValueError:
            continue
        segments.append((label, start, duration))
        start += duration
    return segments


def plot_demos(rows: Sequence[Row], path: Path) -> None:
    """R5: ``demos_figure`` written as a PNG."""
    _save(demos_figure(rows), path)


def demos_figure(rows: Sequence[Row]) -> Figure:
    """R5: each demo episode's maneuvers over time (one strip per episode), outcome beside it."""
    ordered = sorted(rows, key=lambda r: (str(r.get("scenario")), str(r.get("planner") or "peek"),
                                          int(r.get("seed") or 0)))
    fig = _figure(10, 1.4 + 0.5 * max(1, len(ordered)))
    ax = fig.add_subplot()
    seen: set[str] = set()
    for i, row in enumerate(ordered):
        end = 0.0
        for label, start, duration in _timeline(row.get("maneuver_timeline")):
            colour = f"C{MANEUVERS.index(label)}" if label in MANEUVERS else "k"
            ax.broken_barh([(start, duration)], (i - 0.4, 0.8), color=colour,
                           label=None if label in seen else label)
            seen.add(label)
            end = start + duration
        outcome = "goal" if row.get("success") else "no goal"
        hits = float(row.get("collisions_human") or 0)
        ax.text(end + 0.5, i, f"{outcome}, human collisions {hits:g}", va="center", fontsize=8)
    ax.set_yticks(range(len(ordered)), [f"{r.get('scenario')} {r.get('planner') or 'peek'} s{r.get('seed')}"
                                        for r in ordered])
    ax.set_xlabel("time [s]")
    _legend(fig)
    ax.margins(x=0.2)
    ax.grid(alpha=0.3, axis="x")
    return fig


def plot_occlusion(rows: Sequence[Row], path: Path) -> None:
    """R6: ``occlusion_figure`` written as a PNG."""
    _save(occlusion_figure(rows), path)


def occlusion_figure(rows: Sequence[Row]) -> Figure:
    """R6: one panel per column of the occlusion table, a bar per planner and scenario, bootstrap 95 % whiskers.

    The panels are ``measures.occlusion_columns`` (success, collisions, the
    leap-blind metrics the rows record, hidden harm, time to goal), so the
    figure draws exactly the numbers the table states.
    """
    cols = occlusion_columns(rows)
    scenarios = sorted({str(r.get("scenario")) for r in rows})
    planners = [name for name, _ in _by_planner(rows)]
    n_cols = min(4, len(cols))
    n_rows = -(-len(cols) // n_cols)
    fig = _figure(4.2 * n_cols, 3.6 * n_rows)
    width = 0.8 / max(1, len(planners))
    for j, (label, value) in enumerate(cols):
        ax = fig.add_subplot(n_rows, n_cols, j + 1)
        for p, planner in enumerate(planners):
            cis = [bootstrap_mean(value(r) for r in rows if r.get("scenario") == s and r.get("planner") == planner)
                   for s in scenarios]
            means = np.array([c.value for c in cis])
            lo = np.array([c.value - c.lo if np.isfinite(c.lo) else 0.0 for c in cis])
            hi = np.array([c.hi - c.value if np.isfinite(c.hi) else 0.0 for c in cis])
            xs = np.arange(len(scenarios)) + (p - (len(planners) - 1) / 2) * width
            ax.bar(xs, np.nan_to_num(means), width, yerr=np.vstack([lo, hi]), label=planner,
                   color=COLOURS.get(planner), capsize=2)
        ax.set_xticks(np.arange(len(scenarios)), scenarios, fontsize=7, rotation=15)
        ax.set_title(f"{label} / episode" if label not in ("success", "time to goal [s]") else label, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    _legend(fig, fontsize=8, ncol=len(planners))
    return fig


def plot_rear(rows: Sequence[Row], path: Path) -> None:
    """Rear-end panic: ``rear_figure`` written as a PNG."""
    _save(rear_figure(rows), path)


def rear_figure(rows: Sequence[Row]) -> Figure:
    """Rear-end panic (issue 17): panic dodges and time to goal vs walker speed, one row per walker arm.

    Lines are the arms (``peek[+predictor]+rear-<model>``), pooled over hallways, one colour per arm
    in every panel.
    """
    walkers = [str(k[0]) for k in group(rows, ["rear_walkers"])] or ["?"]
    colours = {arm: f"C{k}" for k, (arm, _) in enumerate(_by_planner(rows))}
    fig = _figure(10, 3.4 * len(walkers))
    panels = (
        ("panic dodges / episode", lambda r: float(r.get("panic_dodges") or 0.0)),
        ("time to goal [s] (successful runs)", time_to_goal),
    )
    for i, walker in enumerate(walkers):
        mine = [r for r in rows if str(r.get("rear_walkers")) == walker]
        for j, (label, value) in enumerate(panels):
            ax = fig.add_subplot(len(walkers), 2, 2 * i + j + 1)
            for arm, arow in _by_planner(mine):
                by_speed = group(arow, ["human_speed_mps"])
                _line_with_band(ax, [key[0] for key in by_speed], [[value(r) for r in rs] for rs in by_speed.values()],
                                arm, colour=colours[arm])
            ax.set_title(f"walkers: {walker}", fontsize=9)
            ax.set_xlabel("human speed [m/s]")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    _legend(fig, ncol=3)
    return fig


def plot_emergence(rows: Sequence[Row], path: Path) -> None:
    """Forced emergence: ``emergence_figure`` written as a PNG."""
    _save(emergence_figure(rows), path)


def emergence_figure(rows: Sequence[Row]) -> Figure:
    """Forced emergence (issue 30): at-fault contacts and time to goal against hold distance, per scene and arm.

    One column per scene. Top: at-fault contacts per episode, mean over seeds,
    solid over walker speeds up to the hidden-speed bound, dashed over faster
    walkers. Bottom: mean time to goal of the successful episodes at walker
    speeds up to the bound. Arms are planner and stack (``measures.emergence_stack``).
    """
    scenes = sorted({str(r.get("scenario")) for r in rows})
    fig = _figure(4.2 * max(1, len(scenes)), 6.4)
    for j, scene in enumerate(scenes):
        top = fig.add_subplot(2, max(1, len(scenes)), j + 1)
        bottom = fig.add_subplot(2, max(1, len(scenes)), len(scenes) + j + 1)
        mine = [r for r in rows if r.get("scenario") == scene]
        for planner, prs in _by_planner(mine):
            for stack in sorted({emergence_stack(r) for r in prs}):
                srs = [r for r in prs if emergence_stack(r) == stack]
                label = f"{planner} ({stack})"
                colour = COLOURS.get(planner)
                style = "-" if stack == "shipped" else ":"
                for inside, dash in ((True, style), (False, "--")):
                    part = [r for r in srs if within_bound(r) == inside]
                    by_hold = group([r for r in part if r.get("hold_m") is not None], ["hold_m"])
                    if not by_hold:
                        continue
                    xs = [float(k[0]) for k in by_hold]
                    faults = [np.mean([float(r.get("at_fault_contacts") or 0) for r in g]) for g in by_hold.values()]
                    top.plot(xs, faults, dash, marker="o", ms=2, color=colour,
                             label=label if inside else f"{label}, faster walkers")
                    if inside:
                        times = [np.nanmean(t) if np.isfinite(t := np.array([time_to_goal(r) for r in g])).any()
                                 else np.nan for g in by_hold.values()]
                        bottom.plot(xs, times, style, marker="o", ms=2, color=colour, label=label)
        top.set_title(scene, fontsize=9)
        top.set_ylabel("at-fault contacts / episode", fontsize=8)
        bottom.set_ylabel("time to goal [s] (successes)", fontsize=8)
        bottom.set_xlabel("hold distance [m]", fontsize=8)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    _legend(fig, fontsize=7, ncol=3)
    return fig
