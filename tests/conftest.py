"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

#: ../shared beside the checkout (absent in some clones: tests using it skip).
SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED_DIR.is_dir():
        pytest.skip("../shared is not present")
    return SHARED_DIR


@pytest.fixture(autouse=True)
def _isolated_data_dir(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep every test's run history out of the operator's real data directory."""
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path_factory.mktemp("peekpass-data")))
