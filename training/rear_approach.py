"""Rear approaches in real pedestrian data: when and how a faster walker adjusts behind a slower one.

Reads the ETH (Pellegrini et al., ICCV 2009) and UCY (Lerner et al., 2007)
four-column trajectory files (``training.trajectories``) and finds every
*rear approach*: a follower walking the same way as a leader ahead of them, in
the leader's corridor (lateral offset under ``CORRIDOR_M``), closing in faster
than ``MIN_CLOSING_MPS``, first seen at least ``MIN_START_GAP_M`` behind.
From that moment on the follower's speed and sideways motion (against their
heading at the start) are watched until they pass the leader, the tracks end,
or ``WATCH_STEPS`` steps pass. The adjustment starts at the first step where
the follower has slowed by ``SLOW_FRACTION`` of their start speed (``slow``)
or moves sideways faster than ``SWERVE_MPS`` (``swerve``), whichever comes
first; neither is ``none``. At that step the centre gap and the time to
contact (surface gap over closing speed, ``BODY_REACH_M`` for the two bodies)
of the step before are recorded, with the largest speed reduction and
sideways offset over the approach, and the smallest gap kept.

``python -m training.rear_approach --data ../shared/data/eth_ucy [--json OUT]``
prints the statistics (``docs/PREDICTOR.md``, "Rear approaches"); the rear
model of the predictor (``planner.prediction.rear_yield``) and the yielding
walkers of the simulator (``sim.steering.rear_yield_speeds``) take their
constants from them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from training.trajectories import STEP_S, read_track_file

#: Leader within this lateral offset of the follower's heading line [m].
CORRIDOR_M = 0.7
#: Follower faster than the leader along the follower's heading by at least this [m/s].
MIN_CLOSING_MPS = 0.3
#: The approach is first seen with the leader at least this far ahead (centres) [m].
MIN_START_GAP_M = 2.0
#: ... and at most this far [m].
MAX_START_GAP_M = 6.0
#: A follower slower than this is standing, not approaching [m/s].
MIN_FOLLOWER_MPS = 0.5
#: Leader's velocity along the follower's heading above this: walking the same way [m/s].
MIN_LEADER_ALONG_MPS = 0.1
#: Slowing by this fraction of the start speed marks a slow-down [-].
SLOW_FRACTION = 0.15
#: Sideways speed (across the start heading) above this marks a swerve [m/s].
SWERVE_MPS = 0.3
#: Contact distance of two bodies (two 0.3 m radii) [m].
BODY_REACH_M = 0.6
#: Most steps an approach is watched (4.8 s) [-].
WATCH_STEPS = 12


@dataclass(frozen=True)
class Approach:
    """One rear approach.

    Attributes:
        scene: file stem.
        kind: ``slow``, ``swerve`` or ``none``.
        start_gap_m: centre gap along the follower's heading when first seen [m].
        closing_mps: closing speed when first seen [m/s].
        follower_mps: follower's speed when first seen [m/s].
        onset_gap_m: centre gap at the step before the adjustment (None for ``none``) [m].
        onset_ttc_s: time to contact then (surface gap / closing speed; None for ``none``) [s].
        speed_drop_frac: largest relative speed reduction over the approach [-].
        lateral_offset_m: largest sideways displacement from the start heading line [m].
        min_gap_m: smallest centre gap along the heading while still behind [m].
    """

    scene: str
    kind: str
    start_gap_m: float
    closing_mps: float
    follower_mps: float
    onset_gap_m: float | None
    onset_ttc_s: float | None
    speed_drop_frac: float
    lateral_offset_m: float
    min_gap_m: float


def _velocities(pos: np.ndarray) -> np.ndarray:
    """``(F, P, 2)`` central-difference velocities [m/s] (NaN where a neighbour step is missing)."""
    vel = np.full_like(pos, np.nan)
    vel[1:-1] = (pos[2:] - pos[:-2]) / (2.0 * STEP_S)
    return vel


def approaches_in(pos: np.ndarray, scene: str = "") -> list[Approach]:
    """Every rear approach in one scene grid ``(F, P, 2)`` [m] (NaN: not annotated)."""
    vel = _velocities(pos)
    frames, peds = pos.shape[:2]
    found: list[Approach] = []
    busy_until = np.full((peds, peds), -1, dtype=int)
    for f in range(1, frames - 1):
        ok = ~np.isnan(vel[f, :, 0])
        idx = np.flatnonzero(ok)
        if len(idx) < 2:
            continue
        v = vel[f, idx]
        speed = np.hypot(v[:, 0], v[:, 1])
        for a, i in enumerate(idx):
            if speed[a] < MIN_FOLLOWER_MPS:
                continue
            u = v[a] / speed[a]
            rel = pos[f, idx] - pos[f, i]
            along = rel @ u
            lateral = rel[:, 0] * u[1] - rel[:, 1] * u[0]
            leader_along = v @ u
            closing = speed[a] - leader_along
            cand = (
                (along >= MIN_START_GAP_M)
                & (along <= MAX_START_GAP_M)
                & (np.abs(lateral) < CORRIDOR_M)
                & (leader_along > MIN_LEADER_ALONG_MPS)
                & (closing > MIN_CLOSING_MPS)
            )
            cand[a] = False
            for b in np.flatnonzero(cand):
                j = idx[b]
                if busy_until[i, j] >= f:
                    continue
                event = _follow(pos, vel, f, int(i), int(j), scene)
                busy_until[i, j] = f + WATCH_STEPS
                if event is not None:
                    found.append(event)
    return found


def _follow(pos: np.ndarray, vel: np.ndarray, f0: int, i: int, j: int, scene: str) -> Approach | None:
    """Watch follower ``i`` behind leader ``j`` from step ``f0``; None if the tracks end at once."""
    v0 = vel[f0, i]
    s0 = float(np.hypot(*v0))
    u = v0 / s0
    n = np.array([-u[1], u[0]])
    start = pos[f0, i]
    rel0 = pos[f0, j] - start
    gap0 = float(rel0 @ u)
    closing0 = s0 - float(vel[f0, j] @ u)
    kind = "none"
    onset_gap: float | None = None
    onset_ttc: float | None = None
    prev_gap, prev_closing = gap0, closing0
    min_speed, max_lat, min_gap = s0, 0.0, gap0
    last = min(pos.shape[0] - 2, f0 + WATCH_STEPS)
    watched = 0
    for f in range(f0 + 1, last + 1):
        vi, vj = vel[f, i], vel[f, j]
        if np.isnan(vi[0]) or np.isnan(vj[0]):
            break
        gap = float((pos[f, j] - pos[f, i]) @ u)
        if gap <= 0.0:  # passed
            break
        watched += 1
        speed = float(np.hypot(*vi))
        side = float(vi @ n)
        min_speed = min(min_speed, speed)
        max_lat = max(max_lat, abs(float((pos[f, i] - start) @ n)))
        min_gap = min(min_gap, gap)
        if kind == "none":
            if speed < (1.0 - SLOW_FRACTION) * s0:
                kind = "slow"
            elif abs(side) > SWERVE_MPS:
                kind = "swerve"
            if kind != "none":
                onset_gap = prev_gap
                onset_ttc = max(prev_gap - BODY_REACH_M, 0.0) / max(prev_closing, 1e-3)
        prev_gap, prev_closing = gap, speed - float(vj @ u)
    if watched == 0:
        return None
    return Approach(scene, kind, gap0, closing0, s0, onset_gap, onset_ttc, 1.0 - min_speed / s0, max_lat, min_gap)


def _quantiles(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    q = np.quantile(np.asarray(values, dtype=float), [0.1, 0.25, 0.5, 0.75, 0.9])
    return {name: round(float(x), 3) for name, x in zip(("p10", "p25", "p50", "p75", "p90"), q, strict=True)}


def summarise(events: Sequence[Approach]) -> dict[str, object]:
    """Counts, the slow / swerve / none fractions and quantiles of the onset and the adjustment."""
    total = len(events)
    by_kind = {k: [e for e in events if e.kind == k] for k in ("slow", "swerve", "none")}
    adjusted = by_kind["slow"] + by_kind["swerve"]
    return {
        "approaches": total,
        "scenes": sorted({e.scene for e in events}),
        "fraction": {k: round(len(v) / total, 3) if total else None for k, v in by_kind.items()},
        "onset_gap_m": _quantiles([e.onset_gap_m for e in adjusted if e.onset_gap_m is not None]),
        "onset_ttc_s": _quantiles([e.onset_ttc_s for e in adjusted if e.onset_ttc_s is not None]),
        "speed_drop_frac_slow": _quantiles([e.speed_drop_frac for e in by_kind["slow"]]),
        "lateral_offset_m_swerve": _quantiles([e.lateral_offset_m for e in by_kind["swerve"]]),
        "min_gap_m_adjusted": _quantiles([e.min_gap_m for e in adjusted]),
        "closing_mps": _quantiles([e.closing_mps for e in events]),
        "follower_mps": _quantiles([e.follower_mps for e in events]),
        "definitions": {
            "corridor_m": CORRIDOR_M,
            "min_closing_mps": MIN_CLOSING_MPS,
            "start_gap_m": [MIN_START_GAP_M, MAX_START_GAP_M],
            "slow_fraction": SLOW_FRACTION,
            "swerve_mps": SWERVE_MPS,
            "body_reach_m": BODY_REACH_M,
            "watch_s": WATCH_STEPS * STEP_S,
        },
    }


def measure(data_dir: Path) -> tuple[list[Approach], dict[str, object]]:
    """Approaches in every ``*.txt`` file of ``data_dir`` and their summary.

    Raises: FileNotFoundError when the folder holds no ``.txt`` files.
    """
    files = sorted(Path(data_dir).glob("*.txt"))
    if not files:
        raise FileNotFoundError(f"no trajectory files (*.txt) in {data_dir}")
    events: list[Approach] = []
    for path in files:
        events.extend(approaches_in(read_track_file(path).positions, path.stem))
    return events, summarise(events)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.rear_approach", description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, type=Path, help="folder of ETH/UCY four-column files")
    parser.add_argument("--json", type=Path, default=None, help="also write the summary (and every approach) here")
    args = parser.parse_args(argv)
    try:
        events, stats = measure(args.data)
    except FileNotFoundError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(json.dumps(stats, indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps({"summary": stats, "approaches": [asdict(e) for e in events]}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
