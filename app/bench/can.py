"""``peekpass bench can``: command-to-frame latency, motor-loop rate, fault reaction times.

The CAN drive of the differential-drive robot running the planner of Sharma &
How, "Look Before You Leap: Socially Acceptable High-Speed Ground Robot
Navigation in Crowded Hallways", measured against fake ODrive nodes on a
python-can virtual bus, in one process (as ``peekpass serve --fake-odrive``):

- a 10 Hz planning loop (observe -> planner -> safety governor -> send) runs
  the real planner on the simulated hallway (hardware in the loop: pose from
  wheel odometry); a separate bus handle timestamps every frame on arrival;
- latency: from the planner returning a command to that command's
  ``Set_Input_Vel`` frames for both wheels being on the bus (target p95 <= 5 ms);
- motor loop: the 50 Hz setpoint loop's tick intervals and the gaps between
  frames on the bus while the planner runs (target: the rate holds);
- fault reaction: with the firmware's default 0.1 s heartbeat, the time from
  each injected fault to both axes being IDLE with a zero setpoint.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
import uuid
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from app.cli import UsageError
from drivers import cansimple as cs
from drivers.base import BackendError
from drivers.cansimple import AxisError, AxisState, CmdId
from drivers.fake_odrive import FakeOdrive
from drivers.kinematics import command_to_motors
from drivers.odrive import OdriveBackend, OdriveConfig
from drivers.world import make_world
from planner.registry import available_planners, make_planner
from planner.state import Command

LATENCY_TARGET_P95_MS = 5.0
MOTOR_RATE_HZ = 50.0
PLANNER_RATE_HZ = 10.0
FIFO_PRIORITY = 20
"""SCHED_FIFO priority of the motor-loop thread in the second run."""


class _FrameClock:
    """Timestamps every ``Set_Input_Vel`` on arrival, on its own bus handle and thread."""

    def __init__(self, channel: str) -> None:
        self._bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.frames: list[tuple[float, float, int, float]] = []
        """``(arrival monotonic [s], bus timestamp wall-clock [s], node, velocity)``"""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="frame-clock", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is None:
                continue
            node, cmd = cs.split_id(msg.arbitration_id)
            if cmd == CmdId.SET_INPUT_VEL:
                vel, _ = cs.decode_set_input_vel(msg)
                self.frames.append((time.monotonic(), msg.timestamp, node, vel))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._bus.shutdown()


def _pct(values: list[float] | np.ndarray, q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else float("nan")


def _planning_run(planner_name: str, duration_s: float, priority: int) -> dict[str, Any]:
    from app.safety import SafetyGovernor

    channel = f"bench-{uuid.uuid4().hex[:8]}"
    config = OdriveConfig(channel=channel, fake_odrive=True, motor_thread_priority=priority)
    planner = make_planner(planner_name)
    governor = SafetyGovernor()
    clock = _FrameClock(channel)
    # (planner output monotonic [s], same in wall-clock [s], left, right) of each new setpoint
    samples: list[tuple[float, float, float, float]] = []
    plan_ms: list[float] = []
    ticks = 0
    try:
        drive = OdriveBackend(config, world=make_world("hallway-50", 0))
        with drive:
            geom = drive.config.geometry
            period = 1.0 / PLANNER_RATE_HZ
            start_x = drive.observe().robot.x_m
            start = time.monotonic()
            deadline = start
            last = None
            while time.monotonic() - start < duration_s:
                obs = drive.observe()
                t0 = time.monotonic()
                plan = planner.plan(obs)
                t_out = time.monotonic()
                t_out_wall = time.time()
                plan_ms.append((t_out - t0) * 1e3)
                governor.planner_command(plan.command, t_out)
                decision = governor.govern(t_out, obs.robot, obs.tracks, obs.robot_radius_m)
                motors = command_to_motors(decision.command, geom)
                drive.send(decision.command)
                if last is not None and motors != last:
                    samples.append((t_out, t_out_wall, motors.left_turns_s, motors.right_turns_s))
                last = motors
                drive.advance(period)
                ticks += 1
                deadline += period
                delay = deadline - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -period:
                    deadline = time.monotonic()
            elapsed = time.monotonic() - start
            loop_ticks = np.array(drive.motor_loop_ticks())
            scheduling = str(drive.status().details["motor_loop_scheduling"])
            moved_m = drive.observe().robot.x_m - start_x
    finally:
        time.sleep(0.05)
        clock.close()
    frames = clock.frames
    on_bus, arrived = [], []
    for t_out, t_out_wall, left, right in samples:
        bus_t: dict[int, float] = {}
        rx_t: dict[int, float] = {}
        for t_rx, t_bus, node, vel in frames:
            if t_bus < t_out_wall or node in bus_t:
                continue
            if vel == np.float32((left, right)[node]):
                bus_t[node], rx_t[node] = t_bus, t_rx
            if len(bus_t) == 2:
                break
        if len(bus_t) == 2:
            on_bus.append((max(bus_t.values()) - t_out_wall) * 1e3)
            arrived.append((max(rx_t.values()) - t_out) * 1e3)
    loop_ticks = loop_ticks[loop_ticks >= start]
    intervals_ms = np.diff(loop_ticks) * 1e3
    t_wall0 = time.time() - (time.monotonic() - start)
    bus_times = np.array([t for _, t, node, _ in frames if node == 0 and t >= t_wall0])
    gaps_ms = np.diff(bus_times) * 1e3
    return {
        "planner": planner_name,
        "scheduling": scheduling,
        "duration_s": elapsed,
        "planner_ticks": ticks,
        "planner_rate_hz": ticks / elapsed,
        "plan_ms_median": _pct(plan_ms, 50),
        "plan_ms_p95": _pct(plan_ms, 95),
        "robot_moved_m": moved_m,
        "latency_samples": len(on_bus),
        "latency_unmatched": len(samples) - len(on_bus),
        "latency_ms_median": _pct(on_bus, 50),
        "latency_ms_p95": _pct(on_bus, 95),
        "latency_ms_max": max(on_bus) if on_bus else float("nan"),
        "arrival_latency_ms_median": _pct(arrived, 50),
        "arrival_latency_ms_p95": _pct(arrived, 95),
        "motor_loop_rate_hz": (len(loop_ticks) - 1) / (loop_ticks[-1] - loop_ticks[0])
        if len(loop_ticks) > 1
        else 0.0,
        "motor_interval_ms_median": _pct(intervals_ms, 50),
        "motor_interval_ms_p95": _pct(intervals_ms, 95),
        "motor_interval_ms_max": float(intervals_ms.max()) if len(intervals_ms) else float("nan"),
        "bus_frames_per_s_node0": len(bus_times) / elapsed,
        "bus_gap_ms_p95": _pct(gaps_ms, 95),
        "bus_gap_ms_max": float(gaps_ms.max()) if len(gaps_ms) else float("nan"),
    }


def _time_to_stop(
    inject: Callable[[OdriveBackend, FakeOdrive], None], hold_lock: bool = False
) -> float:
    """Seconds from ``inject`` to both axes IDLE with zero setpoint (firmware-default timing)."""
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    drive = OdriveBackend(OdriveConfig(channel=channel, fake_odrive=True))
    with drive:
        fake = drive.fake
        assert fake is not None
        drive.send(Command(0.5, 0.0))
        time.sleep(0.1)

        def stopped() -> bool:
            return all(
                fake.axis(n).state == AxisState.IDLE and fake.axis(n).vel_setpoint_turns_s == 0.0
                for n in (0, 1)
            ) or (hold_lock and fake.axis(0).state == AxisState.IDLE)

        start = time.monotonic()
        inject(drive, fake)
        while not stopped() and time.monotonic() - start < 3.0:
            if not hold_lock:
                try:
                    drive.send(Command(0.5, 0.0))
                except BackendError:
                    pass  # the drive refuses while faulted
            time.sleep(0.002)
        elapsed = time.monotonic() - start
        fake.unjam_bus()
        return elapsed


def _stall(drive: OdriveBackend, fake: FakeOdrive) -> None:
    # hold the drive's send lock from a helper thread for 1 s: the loop goes silent
    lock = drive._send_lock  # noqa: SLF001 - the bench simulates a stalled motor loop

    def hold() -> None:
        with lock:
            time.sleep(1.0)

    threading.Thread(target=hold, daemon=True).start()


def _fault_reactions() -> dict[str, float]:
    return {
        "heartbeat_loss_s": _time_to_stop(lambda d, f: f.stop_heartbeats(1)),
        "axis_error_s": _time_to_stop(lambda d, f: f.raise_axis_error(0, AxisError.MOTOR_FAILED)),
        "bus_error_s": _time_to_stop(lambda d, f: f.jam_bus()),
        "stalled_loop_watchdog_s": _time_to_stop(_stall, hold_lock=True),
    }


def _verdicts(result: dict[str, Any]) -> None:
    result["latency_target_met"] = bool(result["latency_ms_p95"] <= LATENCY_TARGET_P95_MS)
    result["motor_rate_held"] = bool(
        result["motor_loop_rate_hz"] >= 0.98 * MOTOR_RATE_HZ
        and result["motor_interval_ms_max"] < 2.0 * 1e3 / MOTOR_RATE_HZ
    )


def _print_run(label: str, r: dict[str, Any]) -> None:
    print(f"  [{label}] motor-loop scheduling: {r['scheduling']}")
    print(
        f"    planner     : {r['planner_rate_hz']:.1f} Hz achieved, plan median {r['plan_ms_median']:.1f} ms, "
        f"p95 {r['plan_ms_p95']:.1f} ms, robot moved {r['robot_moved_m']:.1f} m"
    )
    print(
        f"    latency     : planner output -> both Set_Input_Vel on the bus (interface timestamp): "
        f"median {r['latency_ms_median']:.3f} ms, p95 {r['latency_ms_p95']:.3f} ms, "
        f"max {r['latency_ms_max']:.3f} ms ({r['latency_samples']} samples); "
        f"target p95 <= {LATENCY_TARGET_P95_MS:g} ms: {'met' if r['latency_target_met'] else 'MISSED'}"
    )
    print(
        f"    arrival     : the same frames seen by a receiver thread in this process: "
        f"median {r['arrival_latency_ms_median']:.3f} ms, p95 {r['arrival_latency_ms_p95']:.3f} ms"
    )
    print(
        f"    motor loop  : {r['motor_loop_rate_hz']:.2f} Hz, tick interval median "
        f"{r['motor_interval_ms_median']:.2f} ms, p95 {r['motor_interval_ms_p95']:.2f} ms, "
        f"max {r['motor_interval_ms_max']:.2f} ms: {'held' if r['motor_rate_held'] else 'NOT held'}"
    )
    print(
        f"    bus (node 0): {r['bus_frames_per_s_node0']:.1f} frames/s, gap p95 "
        f"{r['bus_gap_ms_p95']:.2f} ms, max {r['bus_gap_ms_max']:.2f} ms"
    )


def run(args: argparse.Namespace) -> int:
    """Run the CAN benchmark; prints a table, or one JSON object with ``--json``."""
    names = available_planners()
    planner = args.planner or ("peek" if "peek" in names else (names[0] if names else ""))
    if planner not in names:
        raise UsageError(f"planner {planner!r} is not available; available: {', '.join(names)}")
    duration = float(args.duration) if args.duration else 10.0
    runs = {
        "default": _planning_run(planner, duration, 0),
        "fifo": _planning_run(planner, duration, FIFO_PRIORITY),
    }
    for r in runs.values():
        _verdicts(r)
    result: dict[str, Any] = {
        "planner": planner,
        "runs": runs,
        "fault_reaction": _fault_reactions(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"CAN drive bench: fake ODrive nodes on a virtual bus, planner {planner!r} at "
        f"{PLANNER_RATE_HZ:g} Hz, motor loop at {MOTOR_RATE_HZ:g} Hz, {duration:g} s per run"
    )
    for label, r in runs.items():
        _print_run(label, r)
    print("  time to stop (0.1 s heartbeat, 0.2 s drive watchdog, default scheduling):")
    for key, value in result["fault_reaction"].items():
        print(f"    {key:<24} {value * 1e3:7.1f} ms")
    return 0
