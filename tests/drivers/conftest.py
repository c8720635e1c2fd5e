"""Fixtures for the drive tests: private virtual CAN channels and fast fake ODrives."""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Iterator

import pytest

from drivers.fake_odrive import FakeOdrive, FakeOdriveConfig
from drivers.odrive import OdriveBackend, OdriveConfig

#: heartbeat period of the fast test drives [s] (the firmware default is 0.1 s);
#: the loss timeout is 3 periods, which must outlast scheduling stalls on a loaded machine
HEARTBEAT_S = 0.05


def wait_until(condition: Callable[[], bool], timeout_s: float = 2.0) -> float:
    """Seconds until ``condition()`` holds; fails the test after ``timeout_s``."""
    start = time.monotonic()
    while not condition():
        if time.monotonic() - start > timeout_s:
            pytest.fail(f"condition not met within {timeout_s} s")
        time.sleep(0.001)
    return time.monotonic() - start


@pytest.fixture
def channel() -> str:
    """A virtual CAN channel no other test shares."""
    return f"test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def fake_config() -> FakeOdriveConfig:
    return FakeOdriveConfig(
        heartbeat_period_s=HEARTBEAT_S, encoder_period_s=0.01, watchdog_timeout_s=0.2
    )


@pytest.fixture
def fake(channel: str, fake_config: FakeOdriveConfig) -> Iterator[FakeOdrive]:
    with FakeOdrive(channel, (0, 1), fake_config) as node:
        yield node


@pytest.fixture
def drive_config(channel: str) -> OdriveConfig:
    return OdriveConfig(channel=channel, heartbeat_period_s=HEARTBEAT_S, startup_timeout_s=1.0)


@pytest.fixture
def drive(fake: FakeOdrive, drive_config: OdriveConfig) -> Iterator[OdriveBackend]:
    """A started drive talking to ``fake`` (separately owned, so tests can inject faults)."""
    backend = OdriveBackend(drive_config)
    backend.start()
    yield backend
    backend.close()
