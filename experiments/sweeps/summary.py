"""Markdown summaries: the measured numbers of each figure beside the paper's claim.

Every summary states its verdict from the numbers alone (``agrees``,
``disagrees`` or ``not measured``) with the rule it used, so a reader can
check it; nothing here is tuned to make a claim come out true.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", claims of §V-§VI.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from experiments.sweeps.emergence_summary import emergence_tables
from experiments.sweeps.figures import PAPER_BASELINES, Figure
from experiments.sweeps.measures import (
    HIDDEN_HARM_METRICS,
    LEAP_BLIND_METRICS,
    clear_gain,
    conflict_harm,
    exploration_ratio,
    hidden_harm,
    markdown_table,
    occlusion_columns,
    recorded,
)
from experiments.sweeps.perception_figure import summary as perception_summary
from experiments.sweeps.rear_summary import rear_end
from experiments.sweeps.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    Row,
    Spread,
    bootstrap_mean,
    bootstrap_ratio,
    collided,
    fraction,
    group,
    spread,
    time_to_goal,
)


def _standard_error(s: Spread) -> float:
    return s.std / math.sqrt(s.n) if s.n > 0 else math.nan


#: A ratio needs this many collision-free episodes to be a point of the R1 curve.
MIN_CURVE_EPISODES = 2


def laned(rows: Sequence[Row]) -> str:
    """R1: mean/spread of average speed per ratio; inverted U if the peak is interior and clear.

    Episodes that ended in a collision are left out of the curve's speed
    statistics (their average speed covers only the run-up to the crash) and
    counted in their own column; a second speed column keeps them (speed up
    to the crash), and the total number of collisions is stated, so no crash
    is dropped from the summary. Rows of the blind arm (c3 = 0, an infinite
    ratio) are stated beside the curve as a reference level, not a point of it.
    """
    blind = [r for r in rows if r.get("planner") == "blind"]
    rows = [r for r in rows if r.get("planner") in (None, "peek")]
    reference = _blind_reference(blind)
    by_ratio = group([{**r, "ratio": exploration_ratio(r)} for r in rows], ["ratio"])
    stats = [(key[0], spread([r for r in rs if not collided(r)], "avg_speed")) for key, rs in by_ratio.items()]
    crashes = [sum(collided(r) for r in rs) for rs in by_ratio.values()]
    body = [
        [f"{ratio:.4g}", s.text(), f"{s.lo:.2f}-{s.hi:.2f}" if s.n else "n/a", spread(rs, "avg_speed").text(),
         f"{c}/{len(rs)}"]
        for (ratio, s), c, rs in zip(stats, crashes, by_ratio.values(), strict=True)
    ]
    out = [markdown_table(["1/(c1 c3)", "avg speed [m/s] (collision-free)", "range",
                   "avg speed [m/s] (all, a crash counts up to it)", "collisions"], body)]
    out.append(f"Collisions: {sum(crashes)} of {sum(len(rs) for rs in by_ratio.values())} episodes "
               "(highway-env's crash or a contact, counted alike for every planner).")
    if reference:
        out.append(reference)
    crashed_all = [ratio for ratio, s in stats if s.n == 0]
    thin = [ratio for ratio, s in stats if 0 < s.n < MIN_CURVE_EPISODES]
    stats = [(ratio, s) for ratio, s in stats if s.n >= MIN_CURVE_EPISODES]
    means = [s.mean for _, s in stats]
    if crashed_all:
        out.append(f"Every episode collided at 1/(c1 c3) = {', '.join(f'{r:.4g}' for r in crashed_all)}.")
    if thin:
        out.append(f"Fewer than {MIN_CURVE_EPISODES} collision-free episodes at 1/(c1 c3) = "
                   f"{', '.join(f'{r:.4g}' for r in thin)}.")
    if crashed_all or thin:
        out.append("The curve is judged on the remaining ratios.")
    if len(stats) < 3:
        out.append("Verdict: **not measured** (fewer than three ratios with collision-free results).")
        return "\n\n".join(out)
    peak = int(np.nanargmax(means))
    peak_s = stats[peak][1]
    margin = _standard_error(peak_s)
    interior = 0 < peak < len(stats) - 1
    clear = interior and means[0] < peak_s.mean - margin and means[-1] < peak_s.mean - margin
    out.append(
        f"Peak mean {peak_s.mean:.2f} m/s at 1/(c1 c3) = {stats[peak][0]:.4g}; lowest ratio "
        f"{means[0]:.2f} m/s, highest ratio {means[-1]:.2f} m/s. Rule: inverted U when the peak is "
        "at an interior ratio and both end ratios lie below it by more than its standard error."
    )
    out.append(f"Verdict: **{'agrees' if clear else 'disagrees'}**.")
    return "\n\n".join(out)


def _blind_reference(blind: Sequence[Row]) -> str:
    """One line on the blind arm's R1 episodes (empty without any)."""
    if not blind:
        return ""
    crashes = sum(collided(r) for r in blind)
    free = spread([r for r in blind if not collided(r)], "avg_speed")
    return (f"Blind arm (c3 = 0, ratio infinite, default c1; a reference, not a point of the curve): average speed "
            f"{free.text()} collision-free, collisions {crashes}/{len(blind)}.")


def _pairs(rows: Sequence[Row], value: Callable[[Row], float], a: str, b: str) -> list[tuple[float, float]]:
    """``(a, b)`` values of planners a and b in the same (scenario, speed, seed) cell, both finite."""
    cells: dict[tuple[object, ...], dict[str, float]] = {}
    for r in rows:
        v = value(r)
        if np.isfinite(v):
            key = (r.get("scenario"), r.get("human_speed_mps"), r.get("seed"))
            cells.setdefault(key, {})[str(r.get("planner"))] = v
    return [(c[a], c[b]) for c in cells.values() if a in c and b in c]


def _yes_no(gain: bool | None) -> str:
    return "not measured" if gain is None else ("yes" if gain else "no")


def _word(gain: bool | None) -> str:
    return "not measured" if gain is None else ("agrees" if gain else "disagrees")


def length(rows: Sequence[Row]) -> str:
    """R2: time to goal per planner and length; peek vs each baseline on paired successful runs.

    Peek beats a baseline at a length when its success rate is at least the
    baseline's and, over runs where both succeeded (same speed and seed), it
    is clearly faster (``clear_gain``). The verdict counts the paper's
    baselines only; other arms (blind) get the same comparison as a reference.
    """
    out = []
    body = []
    for (scenario, planner), rs in group(rows, ["scenario", "planner"]).items():
        t = Spread.of(time_to_goal(r) for r in rs)
        body.append([str(scenario), str(planner), t.text(1), f"{fraction(rs, 'success'):.2f}",
                     spread(rs, "panic_dodges").text(1), str(len(rs))])
    out.append(markdown_table(["hallway", "planner", "time to goal [s] (successes)", "success rate", "panic dodges",
                       "episodes"], body))
    lines = []
    beats: dict[str, dict[str, bool | None]] = {}
    for (scenario,), rs in group(rows, ["scenario"]).items():
        for base in sorted({str(r["planner"]) for r in rs} - {"peek"}):
            pairs = _pairs(rs, time_to_goal, "peek", base)
            sp = fraction([r for r in rs if r.get("planner") == "peek"], "success")
            sb = fraction([r for r in rs if r.get("planner") == base], "success")
            if not pairs:
                gain = None
                lines.append(f"- {scenario}: peek vs {base}: no run where both succeeded "
                             f"(success {sp:.2f} vs {sb:.2f})")
            else:
                tp, tb = float(np.mean([p[0] for p in pairs])), float(np.mean([p[1] for p in pairs]))
                faster = clear_gain([q - p for p, q in pairs], tb)
                gain = None if faster is None else bool(faster and sp >= sb)
                lines.append(f"- {scenario}: peek {tp:.1f} s vs {base} {tb:.1f} s over {len(pairs)} paired runs, "
                             f"success {sp:.2f} vs {sb:.2f}: {_word(gain)}")
            beats.setdefault(str(scenario), {})[base] = gain
    out.append("Paired comparison (same walker speed and seed, both successful):\n" + "\n".join(lines))
    at_100 = {b: g for b, g in beats.get("hallway-100", {}).items() if b in PAPER_BASELINES}
    if not at_100:
        out.append("Verdict: **not measured** at 100 m (no hallway-100 runs with a baseline in this sweep).")
    else:
        wins = sum(1 for g in at_100.values() if g)
        unknown = sum(1 for g in at_100.values() if g is None)
        lost = sum(1 for g in at_100.values() if g is False)
        word = "disagrees" if lost else ("not measured" if unknown else "agrees")
        out.append(f"Verdict at 100 m: **{word}** (peek clearly faster than {wins} of {len(at_100)} baselines"
                   + (f", {unknown} without enough paired runs" if unknown else "") + ").")
    return "\n\n".join(out)


def social(rows: Sequence[Row]) -> str:
    """R3: path changes and personal-space entries per planner over all lengths.

    Peek "causes fewer path changes" than a baseline when, paired by
    (length, speed, seed), the baseline's count minus peek's is clearly
    positive (``clear_gain``, reference the baseline's mean). The claim holds
    when that is so for every baseline but HATEB, and HATEB (which the paper
    calls comparable) is not clearly better than peek.
    """
    body = []
    changes: dict[str, Spread] = {}
    entries: dict[str, Spread] = {}
    for (planner,), rs in group(rows, ["planner"]).items():
        changes[str(planner)] = spread(rs, "human_path_changes")
        entries[str(planner)] = spread(rs, "personal_space_violations")
        body.append([str(planner), changes[str(planner)].text(), entries[str(planner)].text()])
    out = [markdown_table(["planner", "human path changes / episode", "personal-space entries / episode"], body)]
    if "peek" not in changes or not set(changes) & set(PAPER_BASELINES):
        out.append("Verdict: **not measured** (needs peek and at least one baseline).")
        return "\n\n".join(out)

    def count(r: Row) -> float:
        v = r.get("human_path_changes")
        return float(v) if v is not None and not isinstance(v, str) else math.nan

    gains = {}
    for base in sorted(set(changes) & set(PAPER_BASELINES)):
        pairs = _pairs(rows, count, "peek", base)
        gains[base] = clear_gain([q - p for p, q in pairs], changes[base].mean)
    for arm in sorted(set(changes) - set(PAPER_BASELINES) - {"peek"}):
        pairs = _pairs(rows, count, "peek", arm)
        gain = clear_gain([q - p for p, q in pairs], changes[arm].mean)
        out.append(f"Reference arm {arm} (outside the verdict): peek clearly fewer path changes: {_yes_no(gain)}.")
    fewer = [b for b, g in gains.items() if g]
    out.append(f"Peek causes clearly fewer path changes than {len(fewer)} of {len(gains)} baselines "
               f"({', '.join(fewer) or 'none'}); per baseline: "
               + ", ".join(f"{b} {_yes_no(g)}" for b, g in gains.items()) + ".")
    if "hateb" in entries:
        out.append(f"Personal-space entries: peek {entries['peek'].mean:.2f} vs hateb {entries['hateb'].mean:.2f} "
                   "per episode (paper: peek slightly more).")
    # The paper: fewer than every baseline, HATEB comparable. So HATEB only has to not be clearly
    # better than peek; every other baseline must be clearly worse.
    others = {b: g for b, g in gains.items() if b != "hateb"}
    hateb_better = None
    if "hateb" in changes:
        pairs = _pairs(rows, count, "peek", "hateb")
        hateb_better = clear_gain([p - q for p, q in pairs], changes["peek"].mean)
        out.append(f"HATEB clearly fewer path changes than peek: {_yes_no(hateb_better)} "
                   "(the paper calls HATEB comparable).")
    if any(g is False for g in others.values()) or hateb_better:
        verdict = "disagrees"
    elif any(g is None for g in others.values()) or ("hateb" in changes and hateb_better is None):
        verdict = "not measured"
    else:
        verdict = "agrees"
    out.append(f"Verdict (fewest path changes): **{verdict}**.")
    return "\n\n".join(out)


def speed(rows: Sequence[Row]) -> str:
    """R4: peek on vs off by walker speed, with rear-end-panic dodges (blind, c3 = 0, as a reference column)."""
    arms = [p for p in ("peek", "nopeek", "blind") if p in ("peek", "nopeek") or any(r.get("planner") == p for r in rows)]
    body = []
    for (speed_mps,), rs in group(rows, ["human_speed_mps"]).items():
        cells = [f"{speed_mps:.2f}"]
        for planner in arms:
            mine = [r for r in rs if r.get("planner") == planner]
            cells += [spread(mine, "avg_speed").text(), spread(mine, "rear_dodges").text(1),
                      spread(mine, "panic_dodges").text(1)]
        body.append(cells)
    header = ["human speed"] + [f"{p} {what}" for p in arms for what in ("avg speed", "rear dodges", "panic dodges")]
    out = [markdown_table(header, body)]
    slow = [r for r in rows if float(r.get("human_speed_mps") or 0.0) < 1.25]

    def avg(r: Row) -> float:
        v = r.get("avg_speed")
        return float(v) if v is not None and not isinstance(v, str) else math.nan

    pairs = _pairs(slow, avg, "peek", "nopeek")
    if not pairs:
        out.append("Verdict: **not measured** (needs peek and nopeek runs below 1.25 m/s).")
        return "\n\n".join(out)
    on, off = float(np.mean([p[0] for p in pairs])), float(np.mean([p[1] for p in pairs]))
    gain = clear_gain([p - q for p, q in pairs], off)
    out.append(f"Below 1.25 m/s, over {len(pairs)} paired runs: peek-on {on:.2f} m/s vs peek-off {off:.2f} m/s "
               "average speed. Rule: peek-on clearly faster (mean paired gain above 5 % and two standard errors).")
    out.append(f"Verdict (peek-on faster than peek-off among slow walkers): **{_word(gain)}**.")
    return "\n\n".join(out)


def _first_start(timeline: object, label: str) -> float:
    """Start time [s] of the first ``label`` segment of a ``maneuver_timeline``, NaN if none."""
    start = 0.0
    for part in str(timeline or "").split():
        name, _, seconds = part.partition(":")
        if name == label:
            return start
        try:
            start += float(seconds)
        except ValueError:
            return math.nan
    return math.nan


#: Slack when comparing a PASS start from the timeline with a recorded time [s] (both are multiples of dt).
_TIME_SLACK_S = 1e-6


def pass_after_oncoming(row: Row) -> bool | None:
    """Whether the first PASS starts only once the oncoming walker has gone by (None: not recorded).

    Needs the episode's ``oncoming_gone_by_s`` (``experiments.episode``); a
    row without it (an episode stored before it was recorded) cannot be
    judged. No PASS at all fails, as does a walker who never went by.
    """
    if "oncoming_gone_by_s" not in row:
        return None
    pass_s = _first_start(row.get("maneuver_timeline"), "PASS")
    gone = row.get("oncoming_gone_by_s")
    if not math.isfinite(pass_s) or gone is None or isinstance(gone, str) or not math.isfinite(float(gone)):
        return False
    return pass_s >= float(gone) - _TIME_SLACK_S


def _oncoming_rule(r: Row) -> bool | None:
    base = (bool(r.get("success")) and not collided(r) and float(r.get("personal_space_violations") or 0) == 0
            and _first_start(r.get("maneuver_timeline"), "PEEK") < _first_start(r.get("maneuver_timeline"), "PASS"))
    after = pass_after_oncoming(r)
    return (base and after) if after is not None else (False if not base else None)


#: R5 rule per demo: (what is checked, check on one episode row; None when the row cannot be judged).
DEMO_RULES: dict[str, tuple[str, Callable[[Row], bool | None]]] = {
    "demo-follow": (
        "reaches the goal with no human collision and no personal-space entry",
        lambda r: bool(r.get("success")) and not collided(r) and float(r.get("personal_space_violations") or 0) == 0,
    ),
    "demo-pass-slowing": (
        "reaches the goal with no collision and passes (some PASS ticks)",
        lambda r: bool(r.get("success")) and not collided(r) and float(r.get("time_in_pass_s") or 0) > 0,
    ),
    "demo-oncoming": (
        "peeks first, starts the pass only after the oncoming walker has gone by, no collision and no "
        "personal-space entry, reaches the goal",
        _oncoming_rule,
    ),
}


def _rule_line(label: str, rule: str, checks: Sequence[bool | None]) -> str:
    ok = sum(1 for c in checks if c)
    unknown = sum(1 for c in checks if c is None)
    word = "disagrees" if ok + unknown < len(checks) else ("not measured" if unknown else "agrees")
    extra = f", {unknown} not recorded (re-run them)" if unknown else ""
    return f"- {label}: {rule}: {ok}/{len(checks)} episodes{extra}: **{word}**"


def demos(rows: Sequence[Row]) -> str:
    """R5: the outcome of each hardware-profile scenario, and whether it shows the paper's behaviour.

    The verdict is peek's (rows without a planner count as peek's); other
    planners' episodes (the blind arm) are checked by the same rule as a
    contrast, outside the verdict: a rule the blind planner also meets does
    not tell looking from leaping.
    """
    body = []
    verdicts: list[str] = []
    contrasts: list[str] = []
    for (scenario, planner), rs in group([{**r, "planner": r.get("planner") or "peek"} for r in rows],
                                         ["scenario", "planner"]).items():
        body.append([
            str(scenario),
            str(planner),
            f"{fraction(rs, 'success'):.2f}",
            f"{sum(float(r.get('collisions_human') or 0) for r in rs):g}",
            spread(rs, "min_distance_m").text(2),
            spread(rs, "personal_space_violations").text(1),
            spread(rs, "peeks").text(1),
            spread(rs, "time_in_pass_s").text(1),
            spread(rs, "time_in_follow_s").text(1),
        ])
        if scenario in DEMO_RULES:
            rule, check = DEMO_RULES[str(scenario)]
            line = _rule_line(f"{scenario}" if planner == "peek" else f"{scenario} ({planner})", rule,
                              [check(r) for r in rs])
            (verdicts if planner == "peek" else contrasts).append(line)
    table = markdown_table(["scenario", "planner", "success", "human collisions", "min distance [m]",
                    "personal-space entries", "peeks", "time passing [s]", "time following [s]"], body)
    timelines = "\n".join(f"- {r.get('scenario')} {r.get('planner') or 'peek'} seed {r.get('seed')}: "
                          f"`{r.get('maneuver_timeline', '')}`"
                          + (f" (oncoming walker gone by at {float(r['oncoming_gone_by_s']):.1f} s)"
                             if r.get("oncoming_gone_by_s") is not None else "")
                          for r in rows)
    parts = [table, "Verdicts (peek):\n" + "\n".join(verdicts)]
    if contrasts:
        parts.append("Same rules on the other arms (contrast, not part of the verdict):\n" + "\n".join(contrasts))
    return "\n\n".join([*parts, "Maneuver timelines:\n" + timelines])


#: R6 bounds: peek's hidden harm at most this share of blind's; its time to goal at most this factor of blind's.
HARM_RATIO_MAX = 0.5
TIME_RATIO_MAX = 1.15
#: R6's rule, fixed before any occlusion run (issue 16).
OCCLUSION_RULE = (
    "peek's hidden collisions + hidden personal-space entries + late detections are at most half of blind's, "
    "its time to goal is within 15 % of blind's, and it is faster than nopeek. Measured as: (1) mean hidden "
    "harm per episode over every occlusion episode, peek / blind <= 0.5 (point estimate; not measured while "
    "the metrics are not recorded or blind's mean is 0, since then there is nothing to halve); (2) mean time "
    "to goal over (scenario, walker speed, seed) cells where both succeeded, peek / blind <= 1.15 (point "
    "estimate); (3) over cells where peek and nopeek both succeeded, the 95 % bootstrap interval of the mean "
    "paired difference nopeek - peek lies above 0. Agrees when all three hold, disagrees when one fails."
)
#: R6's second rule, fixed after the first run on seeds 1000-1009 had shown that most late detections there
#: were people off the robot's path (docs/RESULTS.md, R6), and before any run on seeds 1010 and up.
OCCLUSION_CONFLICT_RULE = (
    "the same three parts, with part (1) on conflict harm = hidden collisions + hidden personal-space "
    "entries + late conflicts (late detections of people on a conflict course, docs/METRICS.md) in place "
    "of hidden harm: peek / blind <= 0.5. Reported beside the first rule, which stays as it was."
)


def occlusion_verdict(
    rows: Sequence[Row], harm_of: Callable[[Row], float] = hidden_harm, harm_name: str = "hidden harm"
) -> tuple[str, list[str]]:
    """R6's verdict word and one line per part of ``OCCLUSION_RULE`` (part 1 on ``harm_of``)."""
    mine = {p: [r for r in rows if r.get("planner") == p] for p in ("peek", "blind", "nopeek")}
    lines: list[str] = []
    parts: list[bool | None] = []
    harm = bootstrap_ratio([harm_of(r) for r in mine["peek"]], [harm_of(r) for r in mine["blind"]])
    blind_harm = bootstrap_mean(harm_of(r) for r in mine["blind"])
    peek_harm = bootstrap_mean(harm_of(r) for r in mine["peek"])
    if peek_harm.n == 0 or blind_harm.n == 0:
        parts.append(None)
        lines.append(f"- (1) {harm_name}: **not measured** (the leap-blind metrics are not in these episodes).")
    elif blind_harm.value == 0.0:
        parts.append(None)
        lines.append(f"- (1) {harm_name}: peek {peek_harm.text()} vs blind {blind_harm.text()} per episode: "
                     "**not measured** (blind never came to it, nothing to halve).")
    else:
        ok = harm.value <= HARM_RATIO_MAX
        parts.append(ok)
        lines.append(f"- (1) {harm_name}: peek {peek_harm.text()} vs blind {blind_harm.text()} per episode, "
                     f"ratio {harm.text()} (<= {HARM_RATIO_MAX:g}): **{'holds' if ok else 'fails'}**.")
    pairs = _pairs(rows, time_to_goal, "peek", "blind")
    if not pairs:
        parts.append(None)
        lines.append("- (2) time to goal vs blind: **not measured** (no cell where both succeeded).")
    else:
        ratio = bootstrap_ratio([p for p, _ in pairs], [b for _, b in pairs], paired=True)
        ok = ratio.value <= TIME_RATIO_MAX
        parts.append(ok)
        lines.append(f"- (2) time to goal peek / blind over {len(pairs)} paired successes: {ratio.text(3)} "
                     f"(<= {TIME_RATIO_MAX:g}): **{'holds' if ok else 'fails'}**.")
    pairs = _pairs(rows, time_to_goal, "peek", "nopeek")
    diff = bootstrap_mean(q - p for p, q in pairs)
    if diff.n < 2:
        parts.append(None)
        lines.append(f"- (3) faster than nopeek: **not measured** ({diff.n} paired successes, need 2).")
    else:
        ok = diff.lo > 0.0
        parts.append(ok)
        lines.append(f"- (3) nopeek - peek time to goal over {diff.n} paired successes: {diff.text()} s "
                     f"(interval above 0): **{'holds' if ok else 'fails'}**.")
    word = "disagrees" if any(p is False for p in parts) else ("not measured" if None in parts else "agrees")
    return word, lines


def occlusion(rows: Sequence[Row]) -> str:
    """R6: per scenario and planner, outcomes and leap-blind metrics with bootstrap 95 % intervals; the rule."""
    cols = occlusion_columns(rows)
    header = ["scenario", "planner", *(name for name, _ in cols)]
    body = []
    order = {name: i for i, name in enumerate(("peek", "nopeek", "blind", "cadrl", "psmm", "hateb"))}
    by_scenario = [(str(k[0]), rs) for k, rs in group(rows, ["scenario"]).items()] + [("all", list(rows))]
    for scenario, rs in by_scenario:
        planners = sorted({str(r.get("planner")) for r in rs}, key=lambda p: (order.get(p, len(order)), p))
        for planner in planners:
            mine = [r for r in rs if r.get("planner") == planner]
            body.append([scenario, planner, *(bootstrap_mean(value(r) for r in mine).text() for _, value in cols)])
    out = [markdown_table(header, body)]
    missing = [n for n in LEAP_BLIND_METRICS if not recorded(rows, n)]
    out.append("Cells: mean [bootstrap 95 % interval] (episodes); time to goal over successful episodes only. "
               "Collisions count human and wall contacts. Hidden harm = " + " + ".join(HIDDEN_HARM_METRICS) + ".")
    if missing:
        out.append(f"Not recorded by these episodes: {', '.join(missing)}.")
    word, lines = occlusion_verdict(rows)
    out.append(f"Rule (fixed before the run): {OCCLUSION_RULE}")
    out.append("\n".join(lines))
    out.append(f"Verdict: **{word}**.")
    if recorded(rows, "late_conflicts"):
        word, lines = occlusion_verdict(rows, conflict_harm, "conflict harm")
        out.append(f"Second rule (fixed before runs on seeds from 1010): {OCCLUSION_CONFLICT_RULE}")
        out.append("\n".join(lines))
        out.append(f"Verdict by the second rule: **{word}**.")
    return "\n\n".join(out)


#: R6 under the fail-safe (issue 30, item 7), fixed before its runs (Thu Dec 24 2026): R6's four scenes,
#: every walker's speed limited to the bound, evaluation seeds from 1000, frozen code
#: (``experiments.sweeps.failsafe_summary`` computes it from the rows of both stacks).
R6_FAILSAFE_RULE = (
    "over R6's four occlusion scenes run with `--walker-speed-limit 1.5` (every simulated person at most the "
    "1.5 m/s hidden-speed bound), walker speeds 0.5/1.0/1.5 m/s, seeds from 1000, at least 100 cases per scene: "
    "(1) peek as shipped has 0 at-fault contacts; (2) peek as shipped has 0 wall contacts; (3) blind raw has at "
    "least one at-fault contact (the scenes bite). (4) Price of safety: mean time to goal of peek as shipped over "
    "blind raw's, over the cases both reach the goal (paired by scene, speed and seed), pooled over the four "
    "scenes with a paired 95 % bootstrap interval, and per scene; the goal holds when the pooled point estimate "
    "is at most 1.25 (the interval is reported beside it). Agrees when (1)-(4) hold; disagrees when (1), (2) or "
    "(4) fails; not measured when an arm is missing or (3) fails. (5) Does looking pay, a hypothesis reported "
    "either way and outside the verdict: with the fail-safe on for all three arms, peek's paired time ratio to "
    "blind's and to nopeek's (both shipped) is below 1 with the interval's upper end below 1."
)


#: The exact wall check (issue 30, docs/PLANNER.md "The wall check"), fixed before its runs.
R6_WALL_CHECK_RULE = (
    "the exact wall check against the code before it (the same commands, `--walker-speed-limit 1.5`, walker speeds "
    "0.5/1.0/1.5 m/s, peek as shipped, `--workers 1`, nice 10). Tuning first: seeds 0-11 at `blind-corner`, looked "
    "at for wall contacts and goals only; nothing is tuned on them unless a wall contact shows, and then the check "
    "is fixed before the fresh seeds run. Then fresh seeds 1200-1211 on R6's four occlusion scenes (36 cases a "
    "scene), the new code and the old one (a worktree at the commit before the change) on the same seeds: "
    "(1) peek as shipped with the new check has 0 wall contacts; (2) it has 0 at-fault contacts; (3) outcomes "
    "(success / collision / stuck or timeout) per scene, both codes; (4) mean time to goal of the new code over "
    "the old, over the cases both reach the goal (paired by scene, speed and seed), pooled with a paired 95 % "
    "bootstrap interval and per scene, reported (a pooled point estimate above 1.05 is called a cost of the "
    "check). Agrees when (1) and (2) hold; disagrees otherwise. 36 cases a scene is short of R6_FAILSAFE_RULE's "
    "100: a check of the change, not that rule's verdict."
)


#: The sweep of the fail-safe's hidden-speed bound (issue 30, item 7), fixed before its runs.
R6_BOUND_SWEEP_RULE = (
    "what each hidden-speed bound costs: R6's four occlusion scenes with `--walker-speed-limit 1.5`, walker speeds "
    "0.5/1.0/1.5 m/s, fresh seeds 1300-1303 (12 cases a scene, 48 a bound), peek as shipped with "
    "`--hidden-speed-bound B` (planner and governor alike) for B = 1.0, 1.5, 2.0 and 2.5 m/s, against blind raw "
    "on the same cases; the code frozen at the commit that adds this rule. Reported per bound, with no verdict: "
    "the price of safety (mean time to goal over blind raw's, over the cases both reach the goal, paired by scene, "
    "speed and seed; pooled with a paired 95 % bootstrap interval, and per scene), the outcomes (success / "
    "collision / stuck or timeout), at-fault contacts split into walkers at or under B and faster than B, and wall "
    "contacts. A hypothesis written before the run and reported either way: the price falls as B falls, and "
    "at-fault contacts show only with walkers faster than B (so only at B = 1.0)."
)


SUMMARIES = {"laned": laned, "length": length, "social": social, "speed": speed, "demos": demos,
             "occlusion": occlusion, "rear": rear_end, "emergence": emergence_tables, "perception": perception_summary}


#: What each ``stack`` of ``experiments.sweeps.config.STACKS`` measures.
STACK_WORDS = {
    "shipped": "the shipped stack (planner + safety governor with its fail-safe, as `serve` runs them)",
    "raw": "the planner alone (`--raw`: no governor, the planner's `failsafe=0`)",
}


def stack_line(rows: Sequence[Row]) -> str:
    """Which stack the rows measured (every table of the summary), from their ``stack`` column."""
    stacks = sorted({str(r.get("stack") or "unrecorded") for r in rows})
    words = "; ".join(f"**{s}**: {STACK_WORDS.get(s, 'stack not recorded')}" for s in stacks)
    return f"Stack: {words}." if stacks else "Stack: no episodes."


def render(figure: Figure, rows: Sequence[Row], image: str, notes: Sequence[str]) -> str:
    """The whole markdown summary of one figure."""
    parts = [f"# {figure.claim_id}: `{figure.name}`", f"Paper: {figure.claim}", f"![{figure.name}]({image})"]
    parts += [f"> {note}" for note in notes]
    parts.append(stack_line(rows))
    ran = [r for r in rows if not r.get("error")]
    failed = len(rows) - len(ran)
    parts.append(f"Episodes: {len(ran)} ran" + (f", {failed} crashed (left out)" if failed else "") + ". "
                 "Table cells with a bracket are the mean [percentile bootstrap 95 % interval, "
                 f"{BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}] (episodes).")
    parts.append(SUMMARIES[figure.name](ran))
    return "\n\n".join(parts) + "\n"
