"""Teleop silence gives a zero command within the documented 0.5 s, counted in ticks.

The runtime runs on an injected clock, 8 ticks per second (0.125 s, exact in
binary), so the ages compared against the 0.5 s teleop timeout are exact and
the test counts ticks instead of timing anything. Before the fix a command
that was fresh at a tick was sent and then held for the whole next period, so
silence reached the robot at the first tick *after* 0.5 s (0.5 to 0.6 s at
10 Hz: the 0.57 to 0.61 s measured over REST in issue 13).
"""

from __future__ import annotations

from pathlib import Path

from app.runtime.loop import Runtime
from planner.state import Command
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend

TICK_HZ = 8.0
PERIOD_S = 1.0 / TICK_HZ


class FakeClock:
    """Monotonic seconds that move only when told to."""

    def __init__(self, start_s: float = 100.0) -> None:
        self.now_s = start_s

    def __call__(self) -> float:
        return self.now_s


def test_the_zero_command_goes_out_at_the_last_tick_within_the_timeout(tmp_path: Path) -> None:
    clock = FakeClock()
    backend = HallwayBackend()
    runtime = Runtime(
        fast_settings(data_dir=tmp_path, tick_hz=TICK_HZ, realtime=False, demo=False, store=False),
        backend=backend, planner=GoalPlanner(), clock=clock,
    )
    runtime.set_mode("teleop")
    runtime.teleop(0.8, 0.0)  # at t0 = 100.0; then silence
    t0 = clock.now_s
    sent: list[tuple[float, Command]] = []
    for _ in range(8):
        runtime.tick()
        sent.append((clock.now_s - t0, backend.sent[-1]))
        clock.now_s += PERIOD_S
    moving = [age for age, cmd in sent if cmd.v_mps != 0.0]
    timeout_s = runtime.settings.teleop_timeout_s
    assert timeout_s == 0.5
    # ticks at ages 0, 0.125, 0.25, 0.375 drive (each held until the next tick <= 0.5 s);
    # the tick at age 0.5 sends the zero
    assert moving == [0.0, 0.125, 0.25, 0.375]
    assert sent[4] == (0.5, Command(0.0, 0.0))
    assert all(cmd == Command(0.0, 0.0) for _, cmd in sent[4:])
    assert runtime.snapshot.decision is not None
    assert runtime.snapshot.decision.source == "timeout"


def test_a_command_repeated_every_tenth_of_a_second_keeps_driving(tmp_path: Path) -> None:
    """Hold-to-drive still works as the page sends it: every 0.1 s, at 10 Hz ticks."""
    clock = FakeClock()
    backend = HallwayBackend()
    runtime = Runtime(
        fast_settings(data_dir=tmp_path, tick_hz=10.0, realtime=False, demo=False, store=False),
        backend=backend, planner=GoalPlanner(), clock=clock,
    )
    runtime.set_mode("teleop")
    for _ in range(20):
        runtime.teleop(0.8, 0.0)
        clock.now_s += 0.05  # the request lands half-way between two ticks
        runtime.tick()
        clock.now_s += 0.05
    assert all(cmd.v_mps > 0.0 for cmd in backend.sent)
