"""``peekpass run --record FILE``: a headless episode recorded like a server mission.

Each tick of ``experiments.episode.run_episode`` becomes the same
``app.snapshot.Snapshot`` the server's loop publishes, the governor's decision included
(so ``/governor`` says what was sent and why; ``--raw`` runs no governor and records none), is
encoded for the dashboard by ``app.frames.FrameEncoder`` and written by a
``Recorder``. Message times are the episode start's wall clock plus
simulated time, so a replay plays at the simulator's pace.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from app.frames import FrameEncoder
from app.recording.metadata import file_metadata
from app.recording.recorder import FileSpec, Recorder
from app.settings import Settings
from app.snapshot import Snapshot, plain_metrics, planner_params, predictor_name
from planner.state import Observation, Planner, PlanResult
from safety import Decision
from sim.backend import SimBackend


class EpisodeRecorder:
    """The ``run_episode`` tick hook that records every tick to one MCAP file.

    Args:
        path: the ``.mcap`` file (overwritten).
        settings: app settings (stream decimation, encoder); defaults when None.
        keep: also keep every recorded snapshot in ``snapshots`` (tests compare them).
    """

    def __init__(self, path: Path, settings: Settings | None = None, keep: bool = False) -> None:
        self.path = Path(path)
        self.settings = settings or Settings(viser=False, store=False)
        self.recorder = Recorder(self.settings)
        self._encoder = FrameEncoder(self.settings)
        self._seq = 0
        self._t0_s = time.time()
        self.snapshots: list[Snapshot] = []
        self.keep = keep

    def __call__(
        self, backend: SimBackend, planner: Planner, obs: Observation, plan: PlanResult, decision: Decision | None
    ) -> None:
        self._seq += 1
        params = planner_params(planner)
        name = planner.name
        if self._seq == 1:
            self.recorder.open(FileSpec("run", self.path, file_metadata(
                scenario=str(backend.scenario_name), seed=backend.metrics().get("seed"), planner=name,
                predictor=predictor_name(planner, plan), params=params, source="run")))
        truth = backend.truth()
        snap = Snapshot(
            seq=self._seq, wall_s=self._t0_s + obs.time_s, obs=obs, plan=plan, decision=decision,
            mode="auto", estop=False, drive=backend.status(), faults=(), mission=None,
            metrics=plain_metrics(backend.metrics()), params=params, params_version=1, planner=name,
            predictor=predictor_name(planner, plan), scenario=str(backend.scenario_name),
            truth={} if truth is None else {"humans_W": truth.humans_W, "radii_m": truth.radii_m,
                                            "velocities_W": truth.velocities_W},
        )
        length, width = backend.hallway_length_m, backend.hallway_width_m
        hallway = None if length is None or width is None else (float(length), float(width))
        snap = self._encoder.encode(snap, hallway)
        if self.keep:
            self.snapshots.append(snap)
        self.recorder.submit(snap, block=True)  # headless: wait rather than drop

    def close(self) -> None:
        """Write the rest and close the file (summary and footer)."""
        self.recorder.close()


def cli_run(args: argparse.Namespace) -> int:
    """``peekpass run``: the episode of ``experiments.episode.cli_run``, recorded with ``--record``."""
    from experiments.episode import cli_run as run

    path = getattr(args, "record", None)
    rosbag = getattr(args, "rosbag", None)
    if not path and not rosbag:
        return run(args)
    if rosbag and Path(rosbag).exists():
        from experiments.errors import UsageError

        raise UsageError(f"{rosbag} exists already; the bag folder must be new")
    with tempfile.TemporaryDirectory(prefix="peekpass-run-") as tmp:
        mcap = Path(path) if path else Path(tmp) / "run.mcap"
        hook = EpisodeRecorder(mcap)
        try:
            code = run(args, on_tick=hook)
        finally:
            hook.close()
        if path:
            # stderr: with --json, stdout stays one JSON object
            size_kb = mcap.stat().st_size / 1024 if mcap.exists() else 0.0
            print(f"peekpass run: recorded to {path} ({size_kb:.0f} KB); replay it with: peekpass replay {path}",
                  file=sys.stderr)
        if rosbag:
            from app.ros.export import export_rosbag

            report = export_rosbag(mcap, rosbag)
            print(f"peekpass run: wrote the ROS 2 bag {rosbag} ({report.ticks} ticks)", file=sys.stderr)
    return code
