"""Tick-by-tick traces of highway-env episodes, to find out who hit whom and why.

``trace_highway_episode`` runs one episode and records, every tick, the
robot's state, the command and label the planner chose, and for every agent
near the robot: its true box (position, heading, speed, lane), whether the
robot saw it, the planner's mean prediction for it one second ahead, and two
gaps to the robot: between the disc bodies the planner reasons with and
between the bodies highway-env collides (``polygon()``). ``collision_summary`` says, for an
episode that ended in a crash, which agent was hit, where on the robot's
box, at what closing speed, and whether that agent was following the robot
in its lane (a rear-end) or moving sideways (a lane change).

Run from the shell::

    python -m experiments.highway.trace --planner peek --seed 7001 --max-time 40 --out trace.jsonl

which writes one JSON object per tick and prints the collision summary.
Reference: Leurent, highway-env (2018) for the bodies and the collision test.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.highway import run_highway_episode
from experiments.highway.config import HighwayLanedConfig
from planner.registry import make_planner
from planner.state import Observation, PlanResult

#: Agents whose centre is this close to the robot's are recorded [m].
NEAR_M = 4.0
#: Look-ahead of the recorded prediction [s].
PREDICTION_AHEAD_S = 1.0


def _point_segment_m(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _separated(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (corners in order)."""
    for poly in (a, b):
        for k in range(len(poly)):
            edge = poly[(k + 1) % len(poly)] - poly[k]
            normal = np.array([-edge[1], edge[0]])
            pa, pb = a @ normal, b @ normal
            if pa.max() < pb.min() or pb.max() < pa.min():
                return True
    return False


def polygon_gap_m(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two convex polygons, corners in order (0 when they overlap) [m]."""
    if not _separated(a, b):
        return 0.0
    return min(
        min(_point_segment_m(p, q[k], q[(k + 1) % len(q)]) for p in P for k in range(len(q)))
        for P, q in ((a, b), (b, a))
    )


def _body(vehicle: Any) -> np.ndarray:
    """The corners highway-env collides (its ``polygon()``, without the closing repeat)."""
    return np.asarray(vehicle.polygon(), dtype=float)[:-1]


@dataclass
class HighwayTrace:
    """What ``trace_highway_episode`` recorded.

    Attributes:
        ticks: one dict per tick (see the module docstring).
        metrics: the episode's metrics.
        settings: the episode's settings.
    """

    ticks: list[dict[str, Any]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    settings: HighwayLanedConfig = field(default_factory=HighwayLanedConfig)

    def write(self, path: Path) -> None:
        """One JSON object per line: the ticks, then ``{"metrics": ...}``."""
        with Path(path).open("w") as handle:
            for tick in self.ticks:
                handle.write(json.dumps(tick) + "\n")
            handle.write(json.dumps({"metrics": self.metrics}, default=str) + "\n")


class _Recorder:
    def __init__(self, settings: HighwayLanedConfig) -> None:
        self.settings = settings
        self.ticks: list[dict[str, Any]] = []

    def __call__(self, tick: int, obs: Observation, plan: PlanResult, env: Any) -> None:
        robot = env.robot
        robot_box = _body(robot)
        ahead = int(round(PREDICTION_AHEAD_S / self.settings.dt_s)) - 1
        predicted: dict[int, list[float]] = {}
        if plan.predicted_W is not None and len(plan.predicted_W):
            k = min(ahead, plan.predicted_W.shape[2] - 1)
            for track, samples in zip(obs.tracks, plan.predicted_W, strict=True):
                predicted[track.track_id] = [round(float(v), 3) for v in samples[:, k].mean(axis=0)]
        seen = {t.track_id: t.radius_m for t in obs.tracks}
        agent_radius = self.settings.agent_radius_m
        agents = []
        for i, agent in enumerate(env.agents):
            centre = np.asarray(agent.position, dtype=float)
            distance = float(np.linalg.norm(centre - robot.position))
            if distance > NEAR_M:
                continue
            leader = env.road.neighbour_vehicles(agent, agent.lane_index)[0]
            agents.append({
                "id": i,
                "xy": [round(float(v), 3) for v in centre],
                "heading": round(float(agent.heading), 4),
                "speed": round(float(agent.speed), 3),
                "lane": int(agent.lane_index[2]),
                "seen": i in seen,
                "pred_1s": predicted.get(i),
                "disc_gap_m": round(distance - obs.robot_radius_m - seen.get(i, agent_radius), 3),
                "box_gap_m": round(polygon_gap_m(robot_box, _body(agent)), 3),
                "follows_robot": leader is robot,
                "crashed": bool(agent.crashed),
            })
        r = obs.robot
        self.ticks.append({
            "tick": tick,
            "t_s": round(obs.time_s, 2),
            "robot_seen": [round(v, 3) for v in (r.x_m, r.y_m, r.theta_rad, r.v_mps, r.omega_radps)],
            "robot_after": [round(float(v), 3) for v in (*robot.position, robot.heading, robot.speed)],
            "robot_lane": int(robot.lane_index[2]),
            "command": [round(plan.command.v_mps, 3), round(plan.command.omega_radps, 3)],
            "label": plan.maneuver.value,
            "p_human": round(float(plan.extras.get("p_human", 0.0)), 4),
            "p_contact": round(float(plan.extras.get("p_contact", 0.0)), 4),
            "rho": round(float(plan.extras.get("rho", 0.0)), 4),
            "crashed": bool(robot.crashed),
            "agents": agents,
        })


def trace_highway_episode(planner: Any, settings: HighwayLanedConfig, *, seed: int = 0) -> HighwayTrace:
    """Run one episode (``experiments.highway.run_highway_episode``) and record every tick."""
    recorder = _Recorder(settings)
    result = run_highway_episode(planner, settings, seed=seed, on_tick=recorder)
    return HighwayTrace(recorder.ticks, dict(result.metrics), settings)


def collision_summary(trace: HighwayTrace, lookback_s: float = 1.0) -> dict[str, Any] | None:
    """Who hit the robot and how, or None when the episode did not end in a crash.

    Returns:
        ``t_s`` of the crash, the agent's ``id``, ``contact`` (the side of the
        robot's box facing the agent: front, rear, left or right), the
        robot's and the agent's speeds and headings, ``closing_mps`` (the
        rate the centres approached over the last tick), whether the agent
        was following the robot in its lane (``rear_end``), whether it had
        moved sideways by more than 0.1 m over ``lookback_s``
        (``agent_changed_lane``), whether it was seen, and the smallest disc
        gap the planner's bodies had at the crash.
    """
    if not trace.ticks or not trace.ticks[-1]["crashed"]:
        return None
    last = trace.ticks[-1]
    hit = [a for a in last["agents"] if a["crashed"]]
    if not hit:
        return {"t_s": last["t_s"] + trace.settings.dt_s, "id": None}
    agent = min(hit, key=lambda a: a["box_gap_m"])
    back = max(0, len(trace.ticks) - 1 - int(round(lookback_s / trace.settings.dt_s)))
    earlier = [a for t in trace.ticks[back:] for a in t["agents"] if a["id"] == agent["id"]]
    x, y, theta, v = last["robot_after"]
    rel = np.array(agent["xy"]) - np.array([x, y])
    along = float(rel @ np.array([np.cos(theta), np.sin(theta)]))
    side = float(rel @ np.array([-np.sin(theta), np.cos(theta)]))
    if abs(along) >= abs(side):
        contact = "front" if along > 0 else "rear"
    else:
        contact = "left" if side > 0 else "right"
    previous = next((a for a in trace.ticks[-2]["agents"] if a["id"] == agent["id"]), None) if len(trace.ticks) > 1 else None
    prev_robot = trace.ticks[-2]["robot_after"] if len(trace.ticks) > 1 else last["robot_after"]
    closing = 0.0
    if previous is not None:
        before = float(np.linalg.norm(np.array(previous["xy"]) - np.array(prev_robot[:2])))
        closing = (before - float(np.linalg.norm(rel))) / trace.settings.dt_s
    return {
        "t_s": round(last["t_s"] + trace.settings.dt_s, 2),
        "id": agent["id"],
        "contact": contact,
        "robot_speed_mps": v,
        "robot_heading_rad": theta,
        "robot_omega_cmd_radps": last["command"][1],
        "label": last["label"],
        "agent_speed_mps": agent["speed"],
        "agent_heading_rad": agent["heading"],
        "agent_lane": agent["lane"],
        "robot_lane": last["robot_lane"],
        "closing_mps": round(closing, 3),
        "rear_end": bool(agent["follows_robot"] and contact == "rear"),
        "agent_changed_lane": bool(earlier and abs(earlier[-1]["xy"][1] - earlier[0]["xy"][1]) > 0.1),
        "agent_seen": agent["seen"],
        "disc_gap_m": agent["disc_gap_m"],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.highway.trace``: trace one episode, write JSON lines, print the crash."""
    parser = argparse.ArgumentParser(prog="python -m experiments.highway.trace", description=main.__doc__)
    parser.add_argument("--planner", default="peek")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=40.0, help="episode time limit [s]")
    parser.add_argument("--out", type=Path, default=None, help="JSON-lines file (one object per tick)")
    args = parser.parse_args(argv)
    trace = trace_highway_episode(make_planner(args.planner), HighwayLanedConfig(max_time_s=args.max_time),
                                  seed=args.seed)
    if args.out is not None:
        trace.write(args.out)
    m = trace.metrics
    print(f"{args.planner} seed {args.seed}: {m['outcome']} after {len(trace.ticks) * trace.settings.dt_s:.1f} s, "
          f"avg speed {m['avg_speed']:.2f} m/s")
    summary = collision_summary(trace)
    if summary is not None:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
