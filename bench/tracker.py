"""``peekpass bench tracker``: the lidar tracker's CLEAR MOT accuracy and identity against the simulator.

Each episode drives the planner (``--planner``, default peek) on the tracker's
own tracks (``perception.LidarPerception`` inside ``SimBackend``) and scores,
tick by tick with ``motmetrics``, the emitted tracks against the ground truth:
the humans some lidar ray hit in that observation (the cameras' rays left
out: they are no input of the tracker), a track matching a human within
``MATCH_M``. Per scene and overall it reports ``mota``, ``idf1``, the ID
switches and the switches per 100 m of robot travel, for two arms: ``clean``
(the detector as it is) and ``faults`` (the fault model's defaults: 10 %
missed detections, 0.05 false positives per scan, 0.05 m noise, 0.1 s latency).

Scenes: hallway-50, overtake and the hidden-people scenes; seeds from
``--first-seed`` (default 1000, the evaluation range; below 1000 for tuning),
``--episodes`` per scene (default 2); ``--max-time`` caps each episode;
``--quick`` runs one short episode of two scenes (tests). Goal (issue 33):
MOTA >= 0.85 and at most 1 ID switch per 100 m, judged (``goal_met``) for
every scene of every arm and for each arm's scenes pooled.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from typing import Any

import motmetrics as mm
import numpy as np

from experiments.episode import run_episode
from perception import FaultParams, PerceptionConfig, TrackerParams
from planner.state import Observation, Planner, PlanResult
from sim.backend import SimBackend

#: the scenes of the goal: the standard hallway, an overtake and the hidden-people scenes
SCENES = ("hallway-50", "overtake", "occluded-oncoming", "doorways", "crossing", "blind-corner")
#: a track matches a human within this distance [m]
MATCH_M = 0.5
#: goal: at least this MOTA ...
GOAL_MOTA = 0.85
#: ... and at most this many ID switches per 100 m of robot travel
GOAL_SWITCHES_PER_100M = 1.0
#: the arms: the detector as it is, and with the fault model's defaults
ARMS: dict[str, FaultParams] = {"clean": FaultParams.none(), "faults": FaultParams()}


@dataclass
class TrackScorer:
    """The ``run_episode`` tick hook that scores one episode's tracks against the lidar's ground truth."""

    acc: mm.MOTAccumulator = field(default_factory=lambda: mm.MOTAccumulator(auto_id=True))
    travel_m: float = 0.0
    _last_xy: np.ndarray | None = None

    def __call__(
        self, backend: SimBackend, planner: Planner, obs: Observation, plan: PlanResult, decision: object
    ) -> None:
        ids, truth_W = backend.lidar_truth()
        hyp_ids = [t.track_id for t in obs.tracks]
        hyp_W = np.array([t.position_W for t in obs.tracks]).reshape(-1, 2)
        dists = mm.distances.norm2squared_matrix(truth_W, hyp_W, max_d2=MATCH_M**2)
        self.acc.update([int(i) for i in ids], hyp_ids, np.sqrt(dists))
        xy = obs.robot.position_W
        if self._last_xy is not None:
            self.travel_m += float(np.hypot(*(xy - self._last_xy)))
        self._last_xy = xy


def _summary(accs: list[mm.MOTAccumulator], travel_m: float) -> dict[str, Any]:
    """MOTA, IDF1 and switches of several episodes' accumulators together."""
    mh = mm.metrics.create()
    names = [str(i) for i in range(len(accs))]
    df = mh.compute_many(accs, metrics=["mota", "idf1", "num_switches", "num_frames", "num_objects",
                                        "num_misses", "num_false_positives"], names=names, generate_overall=True)
    row = df.loc["OVERALL"]
    switches = int(row["num_switches"])
    return {
        "mota": round(float(row["mota"]), 4),
        "idf1": round(float(row["idf1"]), 4),
        "id_switches": switches,
        "switches_per_100m": round(100.0 * switches / travel_m, 3) if travel_m > 0 else None,
        "travel_m": round(travel_m, 2),
        "frames": int(row["num_frames"]),
        "objects": int(row["num_objects"]),
        "misses": int(row["num_misses"]),
        "false_positives": int(row["num_false_positives"]),
    }


def goal_met(summary: dict[str, Any]) -> bool:
    """Whether one ``_summary`` meets the goal: MOTA >= ``GOAL_MOTA`` and <= ``GOAL_SWITCHES_PER_100M``."""
    per_100 = summary["switches_per_100m"]
    return bool(summary["mota"] >= GOAL_MOTA and per_100 is not None and per_100 <= GOAL_SWITCHES_PER_100M)


def measure(
    scenes: tuple[str, ...],
    seeds: list[int],
    planner: str,
    max_time_s: float | None,
    arms: dict[str, FaultParams],
    tracker: TrackerParams | None = None,
) -> dict[str, Any]:
    """Every arm's per-scene and overall scores (see the module doc); ``tracker``: its settings (None: defaults)."""
    out: dict[str, Any] = {}
    for arm, faults in arms.items():
        config = PerceptionConfig(mode="tracker", faults=faults, tracker=tracker or TrackerParams())
        per_scene: dict[str, Any] = {}
        all_accs: list[mm.MOTAccumulator] = []
        all_travel = 0.0
        for scene in scenes:
            accs, travel = [], 0.0
            for seed in seeds:
                scorer = TrackScorer()
                run_episode(scene, planner, seed=seed, max_time_s=max_time_s, on_tick=scorer, panic=False,
                            perception=config)
                accs.append(scorer.acc)
                travel += scorer.travel_m
            per_scene[scene] = _summary(accs, travel)
            per_scene[scene]["goal_met"] = goal_met(per_scene[scene])
            all_accs += accs
            all_travel += travel
        overall = _summary(all_accs, all_travel)
        overall["goal_met"] = goal_met(overall)
        out[arm] = {"scenes": per_scene, "overall": overall}
    return out


def run(args: argparse.Namespace) -> int:
    """``peekpass bench tracker [--json]``."""
    quick = bool(getattr(args, "quick", False))
    scenes = SCENES[:2] if quick else SCENES
    n = 1 if quick else (getattr(args, "episodes", None) or 2)
    first = getattr(args, "first_seed", None)
    first = 1000 if first is None else int(first)
    seeds = list(range(first, first + n))
    max_time = getattr(args, "max_time", None) or (6.0 if quick else None)
    planner = getattr(args, "planner", None) or "peek"
    arms = measure(scenes, seeds, planner, max_time, ARMS)
    report = {"benchmark": "tracker", "planner": planner, "seeds": seeds, "max_time_s": max_time,
              "match_m": MATCH_M, "goal": {"mota": GOAL_MOTA, "switches_per_100m": GOAL_SWITCHES_PER_100M},
              "arms": arms}
    if getattr(args, "json", False):
        print(json.dumps(report, sort_keys=True))
        return 0
    print(f"tracker vs lidar ground truth ({planner} driving, seeds {seeds[0]}-{seeds[-1]}, match {MATCH_M} m)")
    for arm, res in arms.items():
        print(f"\n{'[' + arm + ']':<9}{'scene':<18} {'mota':>6} {'idf1':>6} {'idsw':>5} {'/100m':>6} {'travel':>7}  goal")
        rows = [*res["scenes"].items(), ("overall", res["overall"])]
        for scene, r in rows:
            per = "-" if r["switches_per_100m"] is None else f"{r['switches_per_100m']:.2f}"
            met = "met" if r["goal_met"] else "missed"
            print(f"{'':9}{scene:<18} {r['mota']:6.3f} {r['idf1']:6.3f} {r['id_switches']:5d} {per:>6} "
                  f"{r['travel_m']:7.1f}  {met}")
        missed = [scene for scene, r in res["scenes"].items() if not r["goal_met"]]
        print(f"{'':9}goal (MOTA >= {GOAL_MOTA}, <= {GOAL_SWITCHES_PER_100M:g} switch / 100 m) per scene: "
              + ("met in every scene" if not missed else "missed in " + ", ".join(missed)))
    return 0
