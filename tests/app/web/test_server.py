"""``peekpass serve`` settings: environment first, CLI flags over it, bad values are usage errors."""

from __future__ import annotations

import pytest

from app.cli import UsageError, build_parser
from app.settings import Settings
from app.web.server import settings_from_args


def test_defaults_bind_loopback_8000_on_the_simulator(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("PEEKPASS_HOST", "PEEKPASS_PORT", "PEEKPASS_BACKEND", "PEEKPASS_DEMO"):
        monkeypatch.delenv(name, raising=False)
    s = settings_from_args(build_parser().parse_args(["serve"]))
    assert (s.host, s.port, s.backend, s.scenario, s.demo) == (
        "127.0.0.1", 8000, "sim", "hallway-50", True)


def test_flags_override_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PEEKPASS_PORT", "9001")
    monkeypatch.setenv("PEEKPASS_PLANNER", "nopeek")
    monkeypatch.setenv("PEEKPASS_CAN_INTERFACE", "socketcan")
    args = build_parser().parse_args(["serve", "--port", "9100", "--no-demo", "--viser-port", "9200"])
    s = settings_from_args(args)
    assert s.port == 9100 and s.planner == "nopeek" and s.demo is False and s.viser_port == 9200
    assert s.can_interface == "socketcan"
    assert Settings().port == 9001


def test_bad_values_are_usage_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PEEKPASS_TICK_HZ", "-3")
    with pytest.raises(UsageError, match="^PEEKPASS_TICK_HZ: "):
        settings_from_args(build_parser().parse_args(["serve"]))
    monkeypatch.delenv("PEEKPASS_TICK_HZ")
    with pytest.raises(UsageError, match="^--port: "):
        settings_from_args(build_parser().parse_args(["serve", "--port", "70000"]))
