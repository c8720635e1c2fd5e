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
import pytest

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


@pytest.mark.slow  # ~60 s: `make test-slow` (issue 34: make test within 10 min)
def test_peek_and_blind_with_the_walkers_hidden_in_the_passing_lane() -> None:
    """Measured per seed 0..9, (closest gap to a hidden walker [m], entries into a hidden walker's
    personal space, closest gap to the slow walker, entries), with the fail-safe (issue 30):

    - peek:  hidden 0.49-0.76 m, 2 entries (seeds 7 and 8, at 0.49 and 0.50 m); slow walker
      0.64-0.98 m, no entry.
    - blind: hidden 0.04-0.68 m, 6 entries (seeds 0, 1 (two), 7, 8: 0.04-0.21 m); slow walker
      0.56-0.86 m, no entry.

    Before it (Tue Dec 15 2026, commit 6557f60) neither arm came within 0.41 m of a hidden walker,
    and blind cut back in within the slow walker's personal space on every seed. The fail-safe
    keeps both arms' passes slow enough to stop short of anyone hidden who moves within its
    1.5 m/s bound; these hidden walkers come at 1.5-2.5 m/s, beyond it, and blind, which does
    not fear unseen space, now waits beside the slow walker where they come by closely.
    """
    peek = [measure("peek", s) for s in SEEDS]
    blind = [measure("blind", s) for s in SEEDS]
    assert all(r["success"] and r["collisions"] == 0 for r in peek + blind)
    hidden = {arm: sum(r["hidden_entries"] for r in rows) for arm, rows in (("peek", peek), ("blind", blind))}
    lead = {arm: sum(r["lead_entries"] for r in rows) for arm, rows in (("peek", peek), ("blind", blind))}
    assert hidden["peek"] <= 2 and hidden["blind"] >= 4, hidden
    assert min(r["hidden_closest_m"] for r in peek) > 0.45  # peek keeps clear of them
    assert lead["peek"] == 0 and lead["blind"] == 0, lead
    closer_to_hidden = sum(b["hidden_closest_m"] < p["hidden_closest_m"] for p, b in zip(peek, blind, strict=True))
    assert closer_to_hidden >= 4, closer_to_hidden
