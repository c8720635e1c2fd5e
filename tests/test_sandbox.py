"""Tests run in a sandbox: the operator's home and run history are out of reach."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from tests.conftest import REAL_DATA_DIR, SANDBOX


def test_home_and_the_data_dirs_point_into_the_session_sandbox() -> None:
    for name in ("HOME", "XDG_DATA_HOME", "PEEKPASS_DATA_DIR"):
        assert Path(os.environ[name]).is_relative_to(Path(tempfile.gettempdir())), name
    assert Path(os.environ["HOME"]).is_relative_to(SANDBOX)
    assert Path.home().is_relative_to(SANDBOX)
    assert not REAL_DATA_DIR.is_relative_to(SANDBOX)


def test_the_apps_default_data_dir_is_inside_the_sandbox(monkeypatch) -> None:
    from app.settings import default_data_dir

    monkeypatch.delenv("PEEKPASS_DATA_DIR")
    assert default_data_dir().is_relative_to(SANDBOX)
