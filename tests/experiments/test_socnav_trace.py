"""``experiments.socnav_trace``: a socnav episode re-run tick by tick, each contact with what led to it."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.socnav import Episode, Variant, run_one
from experiments.socnav_trace import contact_lines, report, trace_episode


def _pop_in_scene(tmp_path: Path) -> Path:
    """Person 1 (the robot's) walks 6.6 m along y = 0; person 9 appears standing 1.2 m ahead at 0.8 s."""
    rows = [f"{k * 10} 1 {k * 0.3:.3f} 0.0" for k in range(23)]
    rows += [f"{(k + 2) * 10} 9 1.2 0.0" for k in range(10)]
    path = tmp_path / "pop_in.txt"
    path.write_text("\n".join(rows) + "\n")
    return path


def test_a_person_appearing_on_the_robot_is_traced_as_an_at_fault_pop_in(tmp_path: Path) -> None:
    trace, metrics = trace_episode(str(_pop_in_scene(tmp_path)), 1)
    # The trace re-runs the episode as socnav does: the same outcome and contact counts.
    assert metrics["outcome"] == "collision" and metrics["at_fault_contacts"] == 1
    assert len(trace.ticks) == metrics["ticks"]
    assert [(c["id"], c["kind"]) for c in trace.contacts] == [(9, "at_fault")]
    (line,) = contact_lines(trace, metrics)
    # Nobody was there before 0.8 s: one tick present and seen, the robot braking from it on.
    assert (line["present_ticks"], line["seen_ticks"], line["stop_sent"]) == (1, 1, True)
    assert line["v_at_appear"] > 1.0 and line["gap_at_appear_m"] < 0.05
    assert all(9 not in row["near"] for row in trace.ticks[:8])
    text = report(trace, metrics, window_s=1.0)
    assert text[0].startswith("outcome collision") and text[1].startswith("-- contact at_fault with 9")


@pytest.mark.slow
def test_the_trace_reruns_an_episode_under_its_protocol_variant(tmp_path: Path) -> None:
    path = _pop_in_scene(tmp_path)
    # A bystander 3 m aside gives the annotated field an area.
    path.write_text(path.read_text() + "".join(f"{k * 10} 5 3.0 3.0\n" for k in range(23)))
    variant = Variant("unseen", 1.0)
    row = run_one(Episode(0, str(path), 1), "peek", variant=variant)
    trace, metrics = trace_episode(str(path), 1, "peek", variant)
    assert (metrics["outcome"], metrics["elapsed_s"], metrics["at_fault_contacts"]) == (
        row["outcome"], row["elapsed_s"], row["at_fault_contacts"])
    assert row["protocol_variant"] == "unseen-field/1"
    # Unseen space 1 m behind the start: the fail-safe holds the robot back; on the visible plaza it sets off.
    visible, _ = trace_episode(str(path), 1, "peek")
    assert trace.ticks[5]["v"] < visible.ticks[5]["v"]


def test_under_the_walk_in_a_pop_in_is_a_person_seen_coming_and_a_walk_in_contact_is_marked(tmp_path: Path) -> None:
    # Person 9 of the pop-in scene stands 1.2 m ahead from 0.8 s; walked in (standing for 4 s) they are
    # there from the start: the robot sees them before it moves and does not drive into them.
    path = _pop_in_scene(tmp_path)
    variant = Variant(entry="walk-in", walk_in_max_s=4.0)
    trace, metrics = trace_episode(str(path), 1, "peek", variant)
    assert trace.annotated_from_s[9] == 0.8
    assert 9 in trace.ticks[0]["seen"] and 9 in trace.ticks[1]["near"]
    assert metrics["at_fault_contacts"] == 0
    # Person 8 walks along the robot's line from behind it at 2 m/s while it waits for person 9: they walk
    # into it during their walk-in (before their first frame at 1.2 s), which the trace marks.
    rows = [f"{(k + 3) * 10} 8 {0.5 + k * 0.8:.3f} 0.0" for k in range(8)]
    path = tmp_path / "walk_in_behind.txt"  # a new file: recordings are cached by path
    path.write_text(_pop_in_scene(tmp_path).read_text() + "\n".join(rows) + "\n")
    trace, metrics = trace_episode(str(path), 1, "peek", Variant(entry="walk-in", walk_in_max_s=2.0))
    lines = [line for line in contact_lines(trace, metrics) if line["id"] == 8]
    assert lines and lines[0]["in_walk_in"] and lines[0]["annotated_from_s"] == 1.2
    assert "during their walk-in" in "\n".join(report(trace, metrics, window_s=0.5))
    # Appearing as recorded, the same person has no walk-in.
    plain, plain_metrics = trace_episode(str(path), 1, "peek")
    assert not any(line["in_walk_in"] for line in contact_lines(plain, plain_metrics))
