"""R5's demo-oncoming rule: the pass starts only after the oncoming walker has gone by; and the blind arm."""

from __future__ import annotations

from typing import Any

from experiments.episode import run_episode
from experiments.sweeps import summary
from experiments.sweeps.figures import FIGURES, SweepOptions

#: Peeks at 2 s, follows, starts passing at 9 s.
PEEK_THEN_PASS = "CRUISE:2.0 PEEK:3.0 FOLLOW:4.0 PASS:5.0 CRUISE:3.0"


def _row(gone_by: Any, timeline: str = PEEK_THEN_PASS, planner: str = "peek", seed: int = 0) -> dict[str, Any]:
    row = {"scenario": "demo-oncoming", "planner": planner, "seed": seed, "success": True, "collisions_human": 0,
           "personal_space_violations": 0, "maneuver_timeline": timeline}
    if gone_by != "absent":
        row["oncoming_gone_by_s"] = gone_by
    return row


def test_a_pass_after_the_walker_went_by_meets_the_rule() -> None:
    assert summary.pass_after_oncoming(_row(8.0)) is True
    assert summary.pass_after_oncoming(_row(9.0)) is True  # the same tick counts
    assert "demo-oncoming: peeks first, starts the pass only after" in summary.demos([_row(8.0)])
    assert "1/1 episodes: **agrees**" in summary.demos([_row(8.0)])


def test_a_peek_then_an_early_pass_fails_though_the_old_rule_held() -> None:
    early = _row(9.5)  # peeked first (the old rule's only order check), but passed 0.5 s before the walker went by
    assert summary._first_start(early["maneuver_timeline"], "PEEK") < summary._first_start(
        early["maneuver_timeline"], "PASS")
    assert summary.pass_after_oncoming(early) is False
    assert "0/1 episodes: **disagrees**" in summary.demos([early])
    never = _row(None)  # the walker never went by before the episode ended, yet the robot passed
    assert summary.pass_after_oncoming(never) is False
    no_pass = _row(3.0, timeline="CRUISE:2.0 PEEK:3.0 FOLLOW:20.0")
    assert summary.pass_after_oncoming(no_pass) is False


def test_a_record_without_the_walker_time_is_not_judged() -> None:
    old = _row("absent")
    assert summary.pass_after_oncoming(old) is None
    assert "0/1 episodes, 1 not recorded (re-run them): **not measured**" in summary.demos([old])
    crashed = {**old, "success": False}
    assert "0/1 episodes: **disagrees**" in summary.demos([crashed])


def test_blind_rows_are_a_contrast_outside_the_verdict() -> None:
    text = summary.demos([_row(8.0), _row(9.5, planner="blind")])
    verdicts, contrast = text.split("Same rules on the other arms")
    assert "demo-oncoming: " in verdicts and "1/1 episodes: **agrees**" in verdicts
    assert "demo-oncoming (blind)" in contrast and "0/1 episodes: **disagrees**" in contrast


def test_demo_oncoming_episodes_record_when_the_walker_went_by() -> None:
    result = run_episode("demo-oncoming", "blind", seed=0, max_time_s=14.0)
    gone = result.metrics["oncoming_gone_by_s"]
    assert gone is not None and 0.0 < gone < 14.0
    assert round(gone / 0.1) < result.metrics["ticks"]
    assert "oncoming_gone_by_s" not in run_episode("hallway-25", "follow", seed=0, max_time_s=1.0).metrics



def test_r1_r2_r4_r5_figures_run_the_blind_arm() -> None:
    for name in ("laned", "length", "speed", "demos"):
        planners = {c.planner for c in FIGURES[name].build(SweepOptions())}
        assert "blind" in planners and "peek" in planners, name


def test_blind_is_a_reference_in_r1_r2_r3_not_a_point_or_a_baseline() -> None:
    peek = [{"planner": "peek", "param_c1": 1.0, "param_c3": 10.0 ** -i, "avg_speed": m + j, "seed": s}
            for i, m in enumerate((0.8, 1.6, 1.0)) for s, j in enumerate((-0.05, 0.0, 0.05))]
    blind = [{"planner": "blind", "avg_speed": 2.9, "seed": s} for s in range(3)]
    text = summary.laned(peek + blind)
    assert "**agrees**" in text and "Blind arm (c3 = 0" in text and "2.90" in text
    assert summary.laned(peek + blind).split("Blind arm")[0] == summary.laned(peek).split("Peak mean")[0]
    rows = []
    for seed in range(3):
        for planner, t in (("peek", 40.0), ("cadrl", 60.0), ("blind", 20.0)):
            rows.append({"scenario": "hallway-100", "planner": planner, "human_speed_mps": 0.5, "seed": seed,
                         "success": True, "time_to_goal_s": t + seed, "human_path_changes": 1 if planner == "peek"
                         else 0 if planner == "blind" else 4, "personal_space_violations": 0})
    length = summary.length(rows)
    assert "peek 41.0 s vs blind 21.0 s" in length  # reported ...
    assert "Verdict at 100 m: **agrees** (peek clearly faster than 1 of 1 baselines)" in length  # ... not judged
    social = summary.social(rows)
    assert "Reference arm blind (outside the verdict)" in social and "**agrees**" in social
