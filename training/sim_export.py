"""Export simulator crowds as ETH/UCY-format trajectory files.

Runs the built-in hallway simulator (social-force crowd of Helbing & Molnár,
1995) with the robot standing still at its start, and writes every human's
ground-truth position every 0.4 s in the four-column format the Social GAN
training reads (Gupta et al., CVPR 2018)::

    frame_id  pedestrian_id  x_metres  y_metres

Frame ids step by 10 per 0.4 s; a human who leaves the hallway and re-enters
gets a new id (the simulator's own ids), so no track jumps. Several seeds go
into one file with disjoint frame ranges, separated by a gap of frames, so no
window spans two runs. Usage::

    python -m training.sim_export --scenario hallway-50 --seeds 4 --duration 120 --out sim/hallway.txt
    peekpass train-predictor --data sim/ --epochs 20
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from planner.state import Command
from sim.backend import SimBackend
from sim.scenarios import ScenarioError

STEP_S = 0.4
"""Sampling period of the exported tracks [s] (ETH/UCY annotation rate)."""

FRAMES_PER_STEP = 10
"""Frame-id increment per step, as in most ETH/UCY files."""


def export_sim_tracks(
    out: Path,
    scenario: str = "hallway-50",
    seeds: Sequence[int] = (0,),
    duration_s: float = 120.0,
    human_speed: float | None = None,
    density: float | None = None,
) -> int:
    """Simulate and write tracks; returns the number of rows written.

    Raises:
        sim.scenarios.ScenarioError: unknown scenario or bad parameter.
    """
    rows: list[str] = []
    frame = 0
    steps = int(round(duration_s / STEP_S))
    for seed in seeds:
        backend = SimBackend(scenario, seed=seed, human_speed=human_speed, density=density, stop_on_collision=False)
        with backend:
            for _ in range(steps + 1):
                ids, xy = backend.human_ids, backend.humans_W
                for pid, (x, y) in zip(ids, xy, strict=True):
                    rows.append(f"{frame}\t{seed * 1_000_000 + int(pid)}\t{x:.3f}\t{y:.3f}")
                backend.send(Command.stop())
                backend.advance(STEP_S)
                frame += FRAMES_PER_STEP
        frame += 5 * FRAMES_PER_STEP  # a gap: windows never span two runs
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(rows) + ("\n" if rows else ""))
    return len(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``python -m training.sim_export``)."""
    parser = argparse.ArgumentParser(description="export simulator crowds as ETH/UCY-format tracks")
    parser.add_argument("--scenario", default="hallway-50")
    parser.add_argument("--seeds", type=int, default=1, help="runs with seeds 0..N-1")
    parser.add_argument("--duration", type=float, default=120.0, help="seconds per run")
    parser.add_argument("--human-speed", type=float, default=None)
    parser.add_argument("--density", type=float, default=None)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    try:
        n = export_sim_tracks(
            Path(args.out), args.scenario, range(args.seeds), args.duration, args.human_speed, args.density
        )
    except ScenarioError as exc:
        print(f"sim_export: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {n} rows to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
