"""Trace one ``peekpass socnav`` episode tick by tick: what led to each contact.

``python -m experiments.socnav_trace --data FILE[,FILE..] --ped ID [--planner peek] [--window-s 3]
[--outside-field visible|unseen] [--field-margin-m M] [--entry appear|walk-in] [--walk-in-s S]``
re-runs the episode exactly as ``experiments.socnav.run_one`` does (same scenario,
protocol variant, seed, shipped stack, ``cv`` predictor) and prints, for every human contact, the
ticks before it: the robot's speed and heading, the planner's command and the
one the governor sent (with its reasons and whether the fail-safe clipped),
the maneuver, and the contacted person's true position and velocity relative to
the robot, whether the robot saw them and what it predicted for them (the mean
of the planner's predicted samples one and two seconds ahead, against where
they really were). ``--json`` prints the contacts and their ticks as one object.
Under ``--entry walk-in`` a contact that came before the person's first annotated
frame, during their walk-in (``walk-in/1``: not recorded motion), is marked ``in_walk_in``.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.episode import run_episode
from experiments.errors import UsageError
from experiments.socnav import (
    PREDICTOR,
    VISIBLE,
    Episode,
    Variant,
    _recording,
    episode_scenario,
    variant_from_args,
)
from planner.registry import uses_predictor
from planner.state import Observation, Planner, PlanResult
from safety import Decision
from sim import metrics as sim_metrics
from sim.backend import SimBackend
from sim.replay import ENTRIES, OUTSIDE_FIELD

#: Prediction look-aheads reported [s].
LOOKAHEADS_S = (1.0, 2.0)


@dataclass
class Trace:
    """Everything recorded for one episode.

    Attributes:
        ticks: one row per planner tick (``_tick_row``).
        contacts: one entry per human contact, at its first step.
        truth: every person's true ``(t, x, y)`` per tick.
        annotated_from_s: each replayed person's first annotated frame in episode time [s]
            (before it, under ``walk-in/1``, they were walking in).
    """

    ticks: list[dict[str, Any]] = field(default_factory=list)
    contacts: list[dict[str, Any]] = field(default_factory=list)
    truth: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    annotated_from_s: dict[int, float] = field(default_factory=dict)


def _snapshot(backend: SimBackend) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Every active person's true position and velocity now."""
    return {int(h): (backend.humans_W[i].copy(), backend.human_velocities_W[i].copy())
            for i, h in enumerate(backend.human_ids.tolist())}


def _tick_row(truth: dict[int, tuple[np.ndarray, np.ndarray]], obs: Observation, plan: PlanResult,
              decision: Decision | None) -> dict[str, Any]:
    s = obs.robot
    seen = [t.track_id for t in obs.tracks]
    pred: dict[int, dict[float, list[float]]] = {}
    if plan.predicted_W is not None and len(plan.predicted_W) == len(obs.tracks):
        steps = plan.predicted_W.shape[2]
        for j, track in enumerate(obs.tracks):
            pred[track.track_id] = {}
            for ahead in LOOKAHEADS_S:
                k = min(steps - 1, int(round(ahead / 0.1)) - 1)
                pred[track.track_id][ahead] = np.round(plan.predicted_W[j, :, k].mean(axis=0), 3).tolist()
    near = {}
    for hid, (xy, vel) in truth.items():
        d = float(np.hypot(*(xy - np.array([s.x_m, s.y_m]))))
        if np.isfinite(d) and d < 4.0:
            near[hid] = {"xy": np.round(xy, 3).tolist(), "v": np.round(vel, 3).tolist(), "d": round(d, 3)}
    return {
        "t": round(obs.time_s, 2),
        "xy": [round(s.x_m, 3), round(s.y_m, 3)],
        "theta": round(s.theta_rad, 3),
        "v": round(s.v_mps, 3),
        "plan_v": round(plan.command.v_mps, 3),
        "plan_w": round(plan.command.omega_radps, 3),
        "sent_v": None if decision is None else round(decision.command.v_mps, 3),
        "sent_w": None if decision is None else round(decision.command.omega_radps, 3),
        "maneuver": str(plan.maneuver),
        "reason": plan.reason,
        "gov": [] if decision is None else list(decision.reasons),
        "clipped": None if decision is None else bool(decision.failsafe_clipped),
        "seen": seen,
        "pred": pred,
        "near": near,
    }


def trace_episode(
    data: str, ped_id: int, planner: str = "peek", variant: Variant = VISIBLE
) -> tuple[Trace, dict[str, Any]]:
    """Re-run one socnav episode (under the protocol ``variant``) with a recorder on every tick and every contact.

    Returns:
        The trace and the episode's metrics.
    """
    scenario = episode_scenario(Episode(0, data, ped_id), variant)
    start_s = scenario.replay.start_s if scenario.replay is not None else 0.0
    trace = Trace(annotated_from_s={t.ped_id: round(t.start_s - start_s, 4)
                                    for t in _recording(data).tracks if t.ped_id != ped_id})
    original = sim_metrics._Contacts.update
    clock = {"t": 0.0}
    last: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {"truth": {}}

    def recording_update(self: Any, ids: np.ndarray, touching: np.ndarray, rel_W: np.ndarray,
                         robot_velocity_W: np.ndarray) -> None:
        inside = self.inside.copy() if len(self.inside) == len(ids) else np.zeros(len(ids), dtype=bool)
        if len(self.ids) == len(ids):
            inside[ids != self.ids] = False
        original(self, ids, touching, rel_W, robot_velocity_W)
        entering = np.flatnonzero(touching & ~inside)
        for i in entering.tolist():
            rel = rel_W[i]
            unit = rel / max(float(np.hypot(*rel)), 1e-12)
            toward = float(unit @ robot_velocity_W)
            kind = "at_fault" if toward >= sim_metrics.AT_FAULT_MPS else (
                "at_rest" if float(np.hypot(*robot_velocity_W)) < sim_metrics.AT_REST_MPS else "other_moving")
            trace.contacts.append({"t": round(clock["t"], 2), "id": int(ids[i]), "kind": kind,
                                   "toward_mps": round(toward, 3),
                                   "robot_speed": round(float(np.hypot(*robot_velocity_W)), 3)})

    def on_tick(backend: SimBackend, plan_obj: Planner, obs: Observation, plan: PlanResult,
                decision: Decision | None) -> None:
        clock["t"] = float(backend.time_s)
        trace.ticks.append(_tick_row(last["truth"], obs, plan, decision))
        last["truth"] = _snapshot(backend)
        for hid, (xy, _vel) in last["truth"].items():
            trace.truth.setdefault(hid, []).append((float(backend.time_s), float(xy[0]), float(xy[1])))

    sim_metrics._Contacts.update = recording_update  # type: ignore[method-assign]
    try:
        result = run_episode(scenario, planner, seed=scenario.seed, panic=False,
                             predictor=PREDICTOR if uses_predictor(planner) else None, on_tick=on_tick)
    finally:
        sim_metrics._Contacts.update = original  # type: ignore[method-assign]
    return trace, result.metrics


def _true_at(trace: Trace, hid: int, t: float) -> list[float] | None:
    for ts, x, y in trace.truth.get(hid, []):
        if abs(ts - t) < 0.051:
            return [round(x, 3), round(y, 3)]
    return None


def report(trace: Trace, metrics: dict[str, Any], window_s: float) -> list[str]:
    """Human-readable lines: the outcome, then each contact with the ticks before it."""
    lines = [f"outcome {metrics['outcome']} at {metrics['elapsed_s']:.2f} s; at fault {metrics['at_fault_contacts']}, "
             f"at rest {metrics['at_rest_contacts']}, other moving {metrics['other_moving_contacts']}; "
             f"governor clips {metrics.get('governor_clips')}"]
    for c in trace.contacts:
        present = trace.truth.get(c["id"], [])
        since = f"{present[0][0]:.2f}" if present else "-"
        annotated = trace.annotated_from_s.get(c["id"])
        frame = "" if annotated is None else f", first annotated frame at {annotated:.2f} s"
        walking_in = " (during their walk-in: not recorded motion)" if _in_walk_in(trace, c) else ""
        lines.append(f"-- contact {c['kind']} with {c['id']} at {c['t']:.2f} s (robot {c['robot_speed']} m/s, "
                     f"{c['toward_mps']} m/s towards them); person present from {since} s{frame}{walking_in}")
        for row in trace.ticks:
            if not (c["t"] - window_s - 1e-9 <= row["t"] <= c["t"] + 1e-9):
                continue
            person = row["near"].get(c["id"])
            seen = c["id"] in row["seen"]
            pred = row["pred"].get(c["id"], {})
            dx = dy = float("nan")
            if person is not None:
                dx, dy = person["xy"][0] - row["xy"][0], person["xy"][1] - row["xy"][1]
            bearing = math.degrees(math.atan2(dy, dx) - row["theta"]) if person else float("nan")
            bearing = (bearing + 180) % 360 - 180
            pe = []
            for ahead, p in pred.items():
                real = _true_at(trace, c["id"], row["t"] + ahead)
                if real is not None:
                    pe.append(f"err@{ahead:g}s {math.hypot(p[0] - real[0], p[1] - real[1]):.2f}")
            others = sorted((v["d"], k) for k, v in row["near"].items() if k != c["id"])[:2]
            lines.append(
                f"t {row['t']:5.2f} v {row['v']:.2f} plan {row['plan_v']:.2f}/{row['plan_w']:+.2f} "
                f"sent {row['sent_v']}/{row['sent_w']} {row['maneuver']:<6} "
                f"| person d {person['d'] if person else '-'} bearing {bearing:+.0f} "
                f"v {person['v'] if person else '-'} seen {seen} {' '.join(pe)} "
                f"| others {others} | gov {';'.join(row['gov'])} clip {row['clipped']} {row['reason']}"
            )
    return lines


def _in_walk_in(trace: Trace, contact: dict[str, Any]) -> bool:
    """Whether the contact came before the person's first annotated frame (during a ``walk-in/1`` walk-in)."""
    annotated = trace.annotated_from_s.get(int(contact["id"]))
    return annotated is not None and float(contact["t"]) < annotated - 1e-6


def contact_lines(trace: Trace, metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """One summary per contact: how long the person had been present and seen, and what the robot did.

    ``present_ticks``: the ticks (0.1 s) whose observation had the person present (within 4 m) in
    an unbroken run up to the contact; ``seen_ticks``: of those, the ticks the robot saw them;
    ``gap_at_appear_m``: the surface gap at the run's first tick; ``v_at_appear``: the robot's
    speed then; ``stop_sent``: the command sent on every tick they were seen before
    the contact was below the robot's speed (it was braking); ``plan_stop``: the planner's
    own label on the last tick before the contact; ``annotated_from_s``: the person's first
    annotated frame (episode time) and ``in_walk_in``: whether the contact came before it.
    """
    out = []
    radius = 0.3 + 0.25
    for c in trace.contacts:
        rows = [r for r in trace.ticks if r["t"] <= c["t"] + 1e-9]
        # The ticks of this presence: the run of observations with the person present, up to the contact.
        run: list[dict[str, Any]] = []
        for r in rows:
            run = [*run, r] if c["id"] in r["near"] else []
        seen = [r for r in run if c["id"] in r["seen"]]
        first = run[0] if run else None
        out.append({
            "id": c["id"], "kind": c["kind"], "t": c["t"], "toward_mps": c["toward_mps"],
            "robot_speed": c["robot_speed"],
            "present_ticks": len(run), "seen_ticks": len(seen),
            "annotated_from_s": trace.annotated_from_s.get(c["id"]), "in_walk_in": _in_walk_in(trace, c),
            "gap_at_appear_m": None if first is None else round(first["near"][c["id"]]["d"] - radius, 2),
            "v_at_appear": None if first is None else first["v"],
            "stop_sent": bool(seen) and all(r["sent_v"] is not None and r["sent_v"] < r["v"] + 1e-9 for r in seen),
            "last_maneuver": rows[-1]["maneuver"] if rows else None,
            "last_gov": rows[-1]["gov"] if rows else None,
            "last_reason": rows[-1]["reason"] if rows else None,
            "outcome": metrics["outcome"], "elapsed_s": metrics["elapsed_s"],
        })
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI entry: trace one episode."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--ped", type=int, required=True)
    ap.add_argument("--planner", default="peek")
    ap.add_argument("--window-s", type=float, default=3.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--summary", action="store_true", help="one JSON line per contact (contact_lines)")
    ap.add_argument("--outside-field", choices=OUTSIDE_FIELD, default="visible",
                    help="the protocol variant, as peekpass socnav's flag (default visible)")
    ap.add_argument("--field-margin-m", type=float, default=None, help="unseen only, as peekpass socnav's")
    ap.add_argument("--entry", choices=ENTRIES, default="appear", help="as peekpass socnav's (default appear)")
    ap.add_argument("--walk-in-s", type=float, default=None, help="walk-in only, as peekpass socnav's")
    args = ap.parse_args(argv)
    try:
        variant = variant_from_args(args)
    except UsageError as exc:
        ap.error(str(exc))
    paths = [p for p in args.data.split(",") if p]
    data = next(p for p in paths if any(t.ped_id == args.ped for t in _recording(p).tracks))
    trace, metrics = trace_episode(data, args.ped, args.planner, variant)
    if args.summary:
        for line in contact_lines(trace, metrics):
            print(json.dumps({"ped": args.ped, **line}))
    elif args.json:
        print(json.dumps({"metrics": {k: metrics[k] for k in ("outcome", "elapsed_s", "at_fault_contacts")},
                          "contacts": trace.contacts, "ticks": trace.ticks}))
    else:
        print("\n".join(report(trace, metrics, args.window_s)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
