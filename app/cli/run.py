"""``peekpass run``: one headless episode, recorded to MCAP with ``--record`` (and to a ROS 2 bag with ``--rosbag``)."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from app.settings import Settings
from experiments.episode import cli_run as run
from experiments.errors import UsageError
from recording.episode import EpisodeRecorder


def cli_run(args: argparse.Namespace) -> int:
    """``peekpass run``: the episode of ``experiments.episode.cli_run``, recorded with ``--record``."""

    path = getattr(args, "record", None)
    rosbag = getattr(args, "rosbag", None)
    if not path and not rosbag:
        return run(args)
    if rosbag and Path(rosbag).exists():

        raise UsageError(f"{rosbag} exists already; the bag folder must be new")
    with tempfile.TemporaryDirectory(prefix="peekpass-run-") as tmp:
        mcap = Path(path) if path else Path(tmp) / "run.mcap"
        hook = EpisodeRecorder(mcap, Settings(viser=False, store=False))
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
            # start-up cost: rosbags only for --rosbag
            from app.ros.export import export_rosbag

            report = export_rosbag(mcap, rosbag)
            print(f"peekpass run: wrote the ROS 2 bag {rosbag} ({report.ticks} ticks)", file=sys.stderr)
    return code
