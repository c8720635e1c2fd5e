"""Shared test fixtures, and the sandbox every test runs in.

At import, before any fixture or module-scoped server is built, ``HOME``,
``XDG_DATA_HOME`` and ``PEEKPASS_DATA_DIR`` point into one temporary folder, so
no test (nor a server it spawns, which inherits the environment) can write into
the operator's real home or run history. At session end the run fails if the
real data directory changed anyway.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

#: ../shared beside the checkout (absent in some clones: tests using it skip).
SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"


def _real_data_dir() -> Path:
    """The operator's data directory as ``app.settings.default_data_dir`` finds it."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(os.environ.get("PEEKPASS_DATA_DIR") or Path(base) / "peekpass")


def _fingerprint(directory: Path) -> list[tuple[str, int, int]]:
    """``(path, size, mtime_ns)`` of every file below ``directory`` (empty when absent)."""
    if not directory.is_dir():
        return []
    out = []
    for path in sorted(directory.rglob("*")):
        try:
            st = path.stat()
        except OSError:
            continue
        out.append((str(path.relative_to(directory)), st.st_size, st.st_mtime_ns))
    return out


#: Found once, by the first process: pytest-xdist's workers inherit the sandboxed environment, so
#: they read the real directory from this variable rather than from their (sandboxed) HOME.
REAL_DATA_DIR = Path(os.environ.setdefault("PEEKPASS_TESTS_REAL_DATA_DIR", str(_real_data_dir())))
_REAL_BEFORE = _fingerprint(REAL_DATA_DIR)
SANDBOX = Path(tempfile.mkdtemp(prefix="peekpass-tests-"))
for _name, _sub in (("HOME", "home"), ("XDG_DATA_HOME", "xdg-data"), ("PEEKPASS_DATA_DIR", "data")):
    (SANDBOX / _sub).mkdir()
    os.environ[_name] = str(SANDBOX / _sub)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Fail the run if anything wrote into the operator's real data directory."""
    if _fingerprint(REAL_DATA_DIR) != _REAL_BEFORE:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
        print(f"\nFAILED: the test run changed the real data directory {REAL_DATA_DIR}")
    shutil.rmtree(SANDBOX, ignore_errors=True)


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED_DIR.is_dir():
        pytest.skip("../shared is not present")
    return SHARED_DIR


@pytest.fixture(autouse=True)
def _isolated_data_dir(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Give every test its own run history (inside the session's sandbox)."""
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path_factory.mktemp("peekpass-data")))
