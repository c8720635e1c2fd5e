"""Episodes run again, recorded: ``peekpass sweep --record failures|all`` and the tuning workbench.

Sweeps run their episodes in worker processes (or on a Dask cluster) through
``experiments.sweeps``, which cannot import the app. Episodes are
deterministic under their config (the behaviour golden set checks it), so
once the sweep has written its outputs, the chosen episodes are run again
in this process, with an ``EpisodeRecorder`` (``recording.episode``), to
``<out>/recordings/<episode key>.mcap``. ``failures``: every episode whose
``success`` is false (collision, timeout); ``all``: every episode. Episodes
that raised have nothing to replay; HighwayEnv episodes are not recorded.
A re-run whose tick count or outcome differs from the sweep's is reported:
it would mean the episode was not reproducible.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from experiments.episode import run_episode
from experiments.sweeps.config import EpisodeConfig
from experiments.sweeps.runner import EpisodeOutcome, SweepReport
from perception import parse_perception_spec
from planner.registry import make_episode_planner
from recording.episode import EpisodeRecorder
from recording.stream_settings import StreamSettings


def chosen(report: SweepReport, which: str) -> list[EpisodeOutcome]:
    """The outcomes to record: ``all``, or ``failures`` (ran, but did not succeed)."""
    ran = [o for o in report.outcomes if o.ok and o.config.env == "peekpass"]
    return ran if which == "all" else [o for o in ran if not o.metrics.get("success", False)]


def rerun_recorded(config: EpisodeConfig, path: Path, settings: StreamSettings | None = None) -> dict[str, Any]:
    """Run one ``peekpass`` episode config again in this process, recorded to ``path``; its metrics.

    Args:
        config: the episode.
        path: the ``.mcap`` file.
        settings: the stream decimation counts (the app's ``Settings``; defaults when None).
    """

    c = config
    predictor = {} if c.predictor is None else {"predictor": c.predictor}
    hook = EpisodeRecorder(path, settings)
    try:
        result = run_episode(c.scenario, make_episode_planner(c.planner, c.seed, **c.params, **predictor), seed=c.seed,
                             human_speed=c.human_speed_mps, width_m=c.width_m, density=c.density,
                             max_time_s=c.max_time_s, on_tick=hook,
                             perception=None if c.perception is None else parse_perception_spec(c.perception),
                             crowd_model=c.crowd_model)
    finally:
        hook.close()
    return dict(result.metrics)


def reproduction_note(rerun: dict[str, Any], stored: dict[str, Any]) -> str:
    """Empty when the re-run's tick count and outcome equal the stored ones, else what differs."""
    note = ""
    for key in ("ticks", "outcome"):
        if rerun.get(key) != stored.get(key):
            note = (f"{key} {rerun.get(key)!r} differs from the sweep's "
                    f"{stored.get(key)!r}: the episode did not reproduce")
    return note


def record_outcome(outcome: EpisodeOutcome, folder: Path, settings: StreamSettings | None = None) -> tuple[Path, str]:
    """Run one sweep episode again, recorded; returns the file and a note (empty when it matches)."""
    path = folder / f"{outcome.config.key}.mcap"
    metrics = rerun_recorded(outcome.config, path, settings)
    return path, reproduction_note(metrics, outcome.metrics)
