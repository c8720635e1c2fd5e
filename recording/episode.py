"""``peekpass run --record FILE``: a headless episode recorded like a server mission.

Each tick of ``experiments.episode.run_episode`` becomes the same
``recording.snapshot.Snapshot`` the server's loop publishes, the governor's decision included
(so ``/governor`` says what was sent and why; ``--raw`` runs no governor and records none), is
encoded for the dashboard by ``recording.frames.FrameEncoder`` and written by a
``Recorder``. Message times are the episode start's wall clock plus
simulated time, so a replay plays at the simulator's pace.
"""

from __future__ import annotations

import time
from pathlib import Path

from planner.state import Observation, Planner, PlanResult
from recording.frames import FrameEncoder
from recording.metadata import file_metadata
from recording.recorder import FileSpec, Recorder
from recording.snapshot import Snapshot, plain_metrics, planner_params, predictor_name
from recording.stream_settings import StreamDecimation, StreamSettings
from safety import Decision
from sim.backend import SimBackend


class EpisodeRecorder:
    """The ``run_episode`` tick hook that records every tick to one MCAP file.

    Args:
        path: the ``.mcap`` file (overwritten).
        settings: the stream decimation counts (the app's ``Settings``); ``StreamDecimation``
            defaults when None.
        keep: also keep every recorded snapshot in ``snapshots`` (tests compare them).
    """

    def __init__(self, path: Path, settings: StreamSettings | None = None, keep: bool = False) -> None:
        self.path = Path(path)
        self.settings: StreamSettings = settings or StreamDecimation()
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
