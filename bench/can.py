"""``peekpass bench can``: command-to-frame latency, motor-loop rate, fault reaction times.

The CAN drive of the differential-drive robot running the planner of Sharma &
How, "Look Before You Leap: Socially Acceptable High-Speed Ground Robot
Navigation in Crowded Hallways", measured against fake ODrive nodes:

- a 10 Hz planning loop (observe -> planner -> safety governor -> send) runs
  the real planner on the simulated hallway (hardware in the loop: pose from
  wheel odometry) while the drive's 50 Hz motor loop repeats the setpoint;
- latency: from the planner returning a command to that command's
  ``Set_Input_Vel`` frames for both wheels being on the bus (target p95 <= 5 ms);
- motor loop: its tick intervals and the gaps between frames the drive gets
  while the planner runs (target: the 50 Hz rate holds);
- the fake nodes run in this process on a virtual bus (what ``serve
  --fake-odrive`` does; frames are timed by the interface's send timestamp);
- two runs: default scheduling, then every drive and planner thread under
  SCHED_FIFO, as ``chrt -f 10 peekpass serve`` runs them (needs
  CAP_SYS_NICE; skipped when refused). On a busy machine the difference is
  what the operating system's scheduler, not the drive, adds;
- fault reaction: with the firmware's default 0.1 s heartbeat, the time from
  each injected fault to both axes being IDLE with a zero setpoint.
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from backend import BackendError
from drivers import cansimple as cs
from drivers.cansimple import AxisError, AxisState, CmdId
from drivers.fake_odrive import FakeOdrive
from drivers.kinematics import command_to_motors
from drivers.odrive import OdriveBackend, OdriveConfig
from experiments.errors import UsageError
from planner.registry import available_planners, make_planner
from planner.state import Command
from safety import SafetyGovernor
from sim.backend import SimBackend

LATENCY_TARGET_P95_MS = 5.0
MOTOR_RATE_HZ = 50.0
PLANNER_RATE_HZ = 10.0
REALTIME_PRIORITY = 10
"""SCHED_FIFO priority of the real-time run (``chrt -f 10``)."""

Frame = tuple[float, int, float]
"""``(time [s], node, velocity [turn/s])`` of one ``Set_Input_Vel`` seen on the bus."""


class _FrameClock:
    """Records every ``Set_Input_Vel`` with the virtual interface's send timestamp."""

    def __init__(self, channel: str) -> None:
        self._bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.frames: list[Frame] = []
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
                self.frames.append((msg.timestamp, node, cs.decode_set_input_vel(msg)[0]))

    def close(self) -> list[Frame]:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._bus.shutdown()
        return self.frames


@dataclass
class _LoopRecord:
    samples: list[tuple[float, float, float, float]] = field(default_factory=list)
    """(planner output monotonic [s], same in wall-clock [s], left, right [turn/s]) of new setpoints"""
    plan_ms: list[float] = field(default_factory=list)
    ticks: int = 0
    elapsed_s: float = 0.0
    start_mono: float = 0.0
    loop_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scheduling: str = ""
    moved_m: float = 0.0


def _planning_loop(drive: OdriveBackend, planner_name: str, duration_s: float) -> _LoopRecord:
    planner = make_planner(planner_name)
    governor = SafetyGovernor()
    rec = _LoopRecord()
    geom = drive.config.geometry
    period = 1.0 / PLANNER_RATE_HZ
    start_x = drive.observe().robot.x_m
    rec.start_mono = start = time.monotonic()
    deadline = start
    last = None
    while time.monotonic() - start < duration_s:
        obs = drive.observe()
        t0 = time.monotonic()
        plan = planner.plan(obs)
        t_out, t_out_wall = time.monotonic(), time.time()
        rec.plan_ms.append((t_out - t0) * 1e3)
        governor.planner_command(plan.command, t_out)
        decision = governor.govern(t_out, obs.robot, obs.tracks, obs.robot_radius_m)
        drive.send(decision.command)
        motors = command_to_motors(decision.command, geom)
        if last is not None and motors != last:
            rec.samples.append((t_out, t_out_wall, motors.left_turns_s, motors.right_turns_s))
        last = motors
        drive.advance(period)
        rec.ticks += 1
        deadline += period
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -period:
            deadline = time.monotonic()
    rec.elapsed_s = time.monotonic() - start
    ticks = np.array(drive.motor_loop_ticks())
    rec.loop_ticks = ticks[ticks >= start]
    rec.scheduling = str(drive.status().details["motor_loop_scheduling"])
    rec.moved_m = drive.observe().robot.x_m - start_x
    return rec


def _latencies_ms(
    samples: list[tuple[float, float, float, float]], frames: list[Frame], wall: bool
) -> list[float]:
    """Per new setpoint: time until frames with its values reached both nodes [ms]."""
    out = []
    for t_mono, t_wall, left, right in samples:
        t_out = t_wall if wall else t_mono
        seen: dict[int, float] = {}
        for t, node, vel in frames:
            if t < t_out or node in seen:
                continue
            if vel == np.float32((left, right)[node]):
                seen[node] = t
                if len(seen) == 2:
                    break
        if len(seen) == 2:
            out.append((max(seen.values()) - t_out) * 1e3)
    return out


def _pct(values: list[float] | np.ndarray, q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else float("nan")


def _summary(rec: _LoopRecord, frames: list[Frame], wall: bool, bus: str) -> dict[str, Any]:
    lat = _latencies_ms(rec.samples, frames, wall)
    intervals = np.diff(rec.loop_ticks) * 1e3
    t0 = rec.start_mono if not wall else time.time() - (time.monotonic() - rec.start_mono)
    node0 = np.array([t for t, node, _ in frames if node == 0 and t >= t0])
    gaps = np.diff(node0) * 1e3
    span = rec.loop_ticks[-1] - rec.loop_ticks[0] if len(rec.loop_ticks) > 1 else 0.0
    return {
        "bus": bus,
        "scheduling": rec.scheduling,
        "duration_s": rec.elapsed_s,
        "planner_rate_hz": rec.ticks / rec.elapsed_s,
        "plan_ms_median": _pct(rec.plan_ms, 50),
        "plan_ms_p95": _pct(rec.plan_ms, 95),
        "robot_moved_m": rec.moved_m,
        "latency_samples": len(lat),
        "latency_unmatched": len(rec.samples) - len(lat),
        "latency_ms_median": _pct(lat, 50),
        "latency_ms_p95": _pct(lat, 95),
        "latency_ms_max": max(lat) if lat else float("nan"),
        "motor_loop_rate_hz": (len(rec.loop_ticks) - 1) / span if span > 0 else 0.0,
        "motor_interval_ms_median": _pct(intervals, 50),
        "motor_interval_ms_p95": _pct(intervals, 95),
        "motor_interval_ms_max": float(intervals.max()) if len(intervals) else float("nan"),
        "frames_per_s_node0": len(node0) / rec.elapsed_s,
        "frame_gap_ms_p95": _pct(gaps, 95),
        "frame_gap_ms_max": float(gaps.max()) if len(gaps) else float("nan"),
    }


def _run_in_process(planner: str, duration_s: float) -> dict[str, Any]:
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    clock = _FrameClock(channel)
    try:
        drive = OdriveBackend(
            OdriveConfig(channel=channel, fake_odrive=True), world=SimBackend("hallway-50", seed=0)
        )
        with drive:
            rec = _planning_loop(drive, planner, duration_s)
    finally:
        time.sleep(0.05)
        frames = clock.close()
    return _summary(rec, frames, wall=True, bus="virtual, fake nodes in this process")


def _run_realtime(planner: str, duration_s: float) -> dict[str, Any]:
    """The in-process run from a SCHED_FIFO thread, as under ``chrt -f 10 peekpass serve``.

    Threads started from it (motor loop, notifier, fake nodes) inherit the policy.
    Raises: OSError when real-time scheduling is not permitted.
    """
    out: dict[str, Any] = {}
    failure: list[BaseException] = []

    def work() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
            out.update(_run_in_process(planner, duration_s))
            out["scheduling"] = f"SCHED_FIFO {REALTIME_PRIORITY} (all drive and planner threads)"
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
            failure.append(exc)

    worker = threading.Thread(target=work, name="bench-realtime")
    worker.start()
    worker.join()
    if failure:
        raise failure[0]
    return out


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
    print(f"  [{label}] {r['bus']}; motor-loop scheduling: {r['scheduling']}")
    print(
        f"    planner     : {r['planner_rate_hz']:.1f} Hz achieved, plan median {r['plan_ms_median']:.1f} ms, "
        f"p95 {r['plan_ms_p95']:.1f} ms, robot moved {r['robot_moved_m']:.1f} m"
    )
    print(
        f"    latency     : planner output -> both Set_Input_Vel on the bus: "
        f"median {r['latency_ms_median']:.3f} ms, p95 {r['latency_ms_p95']:.3f} ms, "
        f"max {r['latency_ms_max']:.3f} ms ({r['latency_samples']} samples); "
        f"target p95 <= {LATENCY_TARGET_P95_MS:g} ms: {'met' if r['latency_target_met'] else 'MISSED'}"
    )
    print(
        f"    motor loop  : {r['motor_loop_rate_hz']:.2f} Hz, tick interval median "
        f"{r['motor_interval_ms_median']:.2f} ms, p95 {r['motor_interval_ms_p95']:.2f} ms, "
        f"max {r['motor_interval_ms_max']:.2f} ms: {'held' if r['motor_rate_held'] else 'NOT held'}"
    )
    print(
        f"    frames      : node 0 gets {r['frames_per_s_node0']:.1f} Set_Input_Vel/s, gap p95 "
        f"{r['frame_gap_ms_p95']:.2f} ms, max {r['frame_gap_ms_max']:.2f} ms"
    )


def run(args: argparse.Namespace) -> int:
    """Run the CAN benchmark; prints a table, or one JSON object with ``--json``."""
    names = available_planners()
    planner = args.planner or ("peek" if "peek" in names else (names[0] if names else ""))
    if planner not in names:
        raise UsageError(f"planner {planner!r} is not available; available: {', '.join(names)}")
    duration = float(args.duration) if args.duration else 15.0
    runs = {"default": _run_in_process(planner, duration)}
    try:
        runs["realtime"] = _run_realtime(planner, duration)
    except OSError as exc:
        print(f"(real-time run skipped: {exc})")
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
        f"CAN drive bench: planner {planner!r} at {PLANNER_RATE_HZ:g} Hz, "
        f"motor loop at {MOTOR_RATE_HZ:g} Hz, {duration:g} s per run"
    )
    for label, r in runs.items():
        _print_run(label, r)
    print("  time to stop (0.1 s heartbeat, 0.2 s drive watchdog, in-process fake):")
    for key, value in result["fault_reaction"].items():
        print(f"    {key:<24} {value * 1e3:7.1f} ms")
    return 0
