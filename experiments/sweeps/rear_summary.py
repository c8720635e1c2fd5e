"""Summary of the ``rear`` figure: rear-end panic with rear model none vs yield (issue 17).

The rule was written in docs/RESULTS.md ("Rear-end panic") before the run.
Per predictor and per walker arm (``yield``: the ETH/UCY-fitted walkers,
``blind``: the stress arm whose walkers never yield to the robot from behind),
rear model ``yield`` against ``none`` over the same cells (hallway, walker
speed, seed):

1. panic dodges reduced by at least 80 % (total over the cells; not measured
   when ``none`` has none);
2. time to goal not worse: over cells where both succeeded, the paired
   increase (yield - none) is not a clear gain in the sense of
   ``measures.clear_gain`` (above 5 % of none's mean and two standard errors);
3. collisions (human and wall contacts) not more, in total;
4. personal-space entries not more, in total.

Robot-caused rear contacts (``experiments.rear_contacts``) are shown beside.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from experiments.sweeps.measures import clear_gain, markdown_table, total
from experiments.sweeps.stats import Row, collided, group, spread, time_to_goal

#: Share of ``none``'s panic dodges that ``yield`` must remove.
PANIC_REDUCTION = 0.8


def _cells(rows: Sequence[Row], model: str) -> dict[tuple[object, ...], Row]:
    return {
        (r.get("scenario"), r.get("human_speed_mps"), r.get("seed")): r
        for r in rows if r.get("rear_model") == model
    }


def judge(rows: Sequence[Row]) -> dict[str, bool | None]:
    """The four checks of the rule on one predictor's rows of one walker arm, over shared cells."""
    none, yld = _cells(rows, "none"), _cells(rows, "yield")
    shared = sorted(set(none) & set(yld), key=str)
    a = [none[k] for k in shared]
    b = [yld[k] for k in shared]
    panic_none, panic_yield = total(a, "panic_dodges"), total(b, "panic_dodges")
    panic = None if not shared or panic_none == 0 else panic_yield <= (1.0 - PANIC_REDUCTION) * panic_none
    pairs = [(time_to_goal(p), time_to_goal(q)) for p, q in zip(a, b, strict=True)]
    pairs = [(p, q) for p, q in pairs if math.isfinite(p) and math.isfinite(q)]
    worse = clear_gain([q - p for p, q in pairs], float(np.mean([p for p, _ in pairs])) if pairs else math.nan)
    return {
        "panic reduced >= 80 %": panic,
        "time to goal not worse": None if worse is None else not worse,
        "collisions not more": None if not shared else sum(map(collided, b)) <= sum(map(collided, a)),
        "PS entries not more": None if not shared else (
            total(b, "personal_space_violations") <= total(a, "personal_space_violations")),
    }


def rear_end(rows: Sequence[Row]) -> str:
    """Table per walker arm, predictor and rear model, then the verdict of each (walkers, predictor)."""
    out = []
    body = []
    for (walkers, predictor, model), rs in group(rows, ["rear_walkers", "predictor", "rear_model"]).items():
        body.append([
            str(walkers), str(predictor or "cv"), str(model), str(len(rs)),
            f"{total(rs, 'panic_dodges'):.0f}", f"{total(rs, 'dodge_episodes'):.0f}",
            spread([r for r in rs if math.isfinite(time_to_goal(r))], "time_to_goal_s").text(1),
            f"{sum(map(collided, rs))}", f"{total(rs, 'personal_space_violations'):.0f}",
            f"{total(rs, 'robot_rear_contacts'):.0f}", f"{total(rs, 'rear_contacts'):.0f}",
            f"{sum(1 for r in rs if r.get('success') in (True, 'True', 1))}",
        ])
    out.append(markdown_table(
        ["walkers", "predictor", "rear model", "episodes", "panic dodges", "dodge episodes", "time to goal [s]",
         "collisions", "PS entries", "robot rear contacts", "rear contacts", "successes"], body))
    verdicts = []
    lines = []
    for (walkers, predictor), rs in group(rows, ["rear_walkers", "predictor"]).items():
        checks = judge(rs)
        ok = [c for c in checks.values()]
        word = "disagrees" if any(c is False for c in ok) else ("not measured" if any(c is None for c in ok)
                                                                 else "agrees")
        verdicts.append(word)
        detail = ", ".join(f"{k}: {'yes' if v else ('no' if v is False else 'n/a')}" for k, v in checks.items())
        lines.append(f"- walkers {walkers}, predictor {predictor or 'cv'}: **{word}** ({detail})")
    out.append("Rule (docs/RESULTS.md, written before the run), yield vs none over the same cells:\n"
               + "\n".join(lines))
    overall = "disagrees" if "disagrees" in verdicts else ("not measured" if "not measured" in verdicts or not verdicts
                                                             else "agrees")
    out.append(f"Verdict (every predictor, both walker arms): **{overall}**.")
    return "\n\n".join(out)
