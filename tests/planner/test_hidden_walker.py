"""What ``peek`` and ``blind`` each do to the walkers hidden in the passing lane (occluded-oncoming, seeds 0-9).

In ``occluded-oncoming`` (sim/layouts.py) the robot comes up behind a slow
walker while two faster walkers come the other way down the passing lane, in
the slow walker's sensor shadow. Over the tuning seeds 0-9 this measures, per
arm, how close the robot comes to those hidden walkers and how often it enters
their personal space, and states the difference as counts (docs/RESULTS.md,
R6, has the same scene on evaluation seeds). The arms differ only in c3 and
in which rho carries it: ``peek`` fears unseen space and is credited for
looking, ``blind`` has no fear of it.
"""

from __future__ import annotations

import functools

import numpy as np

from planner.registry import make_planner
from sim.backend import SimBackend

SEEDS = range(10)
PERSONAL_SPACE_M = 0.5


@functools.cache
def measure(planner_name: str, seed: int) -> dict[str, float]:
    """One episode: the closest body gap to the hidden walkers and the entries into their personal space."""
    backend = SimBackend("occluded-oncoming", seed=seed)
    planner = make_planner(planner_name, seed=seed)
    start = backend.humans_W
    role_of: dict[int, str] = {}
    for spec in backend.scenario.placed:
        k = int(np.argmin(np.hypot(start[:, 0] - spec.x_m, start[:, 1] - spec.y_m)))
        role_of[int(backend.human_ids[k])] = "hidden" if spec.role == "hidden-oncoming" else spec.role
    radius = backend.profile.radius_m
    out: dict[str, float] = {"hidden_closest_m": np.inf, "hidden_entries": 0, "lead_closest_m": np.inf, "lead_entries": 0}
    inside: set[int] = set()
    with backend:
        while not backend.done:
            result = planner.plan(backend.observe())
            backend.send(result.command)
            backend.advance(0.1)
            here = np.array([backend.robot_state.x_m, backend.robot_state.y_m])
            gaps = np.hypot(*(backend.humans_W - here).T) - backend.human_radii_m - radius
            for k, hid in enumerate(int(i) for i in backend.human_ids):
                role = role_of.get(hid)
                if role not in ("hidden", "lead"):
                    continue
                out[f"{role}_closest_m"] = min(out[f"{role}_closest_m"], float(gaps[k]))
                if gaps[k] < PERSONAL_SPACE_M and hid not in inside:
                    out[f"{role}_entries"] += 1
                    inside.add(hid)
                elif gaps[k] >= PERSONAL_SPACE_M:
                    inside.discard(hid)
        metrics = dict(backend.metrics())
    out["success"] = float(metrics["outcome"] == "success")
    out["collisions"] = float(metrics["collisions_human"])  # type: ignore[arg-type]
    return out


def test_peek_and_blind_with_the_walkers_hidden_in_the_passing_lane() -> None:
    """Measured on Tue Dec 15 2026 (commit 6557f60), per seed 0..9, (closest gap to a hidden walker
    [m], entries into a hidden walker's personal space, closest gap to the slow walker, entries):

    - peek:  hidden 0.50-0.69 m, 1 entry (seed 2, at 0.50 m); slow walker 0.65-0.78 m except seed 4
      (0.36 m, 2 entries).
    - blind: hidden 0.41-0.69 m, 1 entry (seed 4, 0.41 m); slow walker 0.39-0.48 m on every seed,
      1 entry each (10).

    So in this scene neither arm leaps into the hidden walkers (the robot does not close in fast
    enough on the hidden lane for that); the arms differ in how they pass the slow walker: blind cuts
    back in within the slow walker's personal space on every seed, peek on one.
    """
    peek = [measure("peek", s) for s in SEEDS]
    blind = [measure("blind", s) for s in SEEDS]
    assert all(r["success"] and r["collisions"] == 0 for r in peek + blind)
    hidden = {arm: sum(r["hidden_entries"] for r in rows) for arm, rows in (("peek", peek), ("blind", blind))}
    lead = {arm: sum(r["lead_entries"] for r in rows) for arm, rows in (("peek", peek), ("blind", blind))}
    assert hidden["peek"] <= 1 and hidden["blind"] <= 1, hidden
    assert min(r["hidden_closest_m"] for r in peek + blind) > 0.35  # nobody comes near contact
    assert lead["blind"] >= 9 and lead["peek"] <= 2, lead
    closer_to_lead = sum(b["lead_closest_m"] < p["lead_closest_m"] for p, b in zip(peek, blind, strict=True))
    assert closer_to_lead >= 8, closer_to_lead
