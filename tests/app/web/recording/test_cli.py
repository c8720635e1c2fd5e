"""The recording commands from the command line: ``run --record``, ``replay``, ``replan``, ``serve --foxglove-port``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import build_parser, main
from app.web.server import settings_from_args
from recording.reader import read_recording


def test_run_record_writes_the_episode_and_prints_its_metrics(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.mcap"
    code = main(["run", "--scenario", "hallway-25", "--planner", "blind", "--max-time", "0.5",
                 "--json", "--record", str(path)])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    rec = read_recording(path)
    assert rec.ticks == metrics["ticks"] == 5 and not rec.truncated


def test_replay_and_replan_refuse_a_missing_or_foreign_file(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tmp_path / "none.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err
    foreign = tmp_path / "notes.mcap"
    foreign.write_text("not an MCAP file")
    assert main(["replan", str(foreign), "--planner", "peek"]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert main(["replay", str(foreign)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert main(["replay", str(foreign), "--host", "0.0.0.0"]) == 2  # loopback only


def test_serve_takes_the_foxglove_port() -> None:
    args = build_parser().parse_args(["serve", "--foxglove-port", "8765"])
    assert settings_from_args(args).foxglove_port == 8765
    assert settings_from_args(build_parser().parse_args(["serve"])).foxglove_port is None
