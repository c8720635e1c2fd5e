"""The CAN backend: two ODrive axes (left, right wheel) over CAN Simple, with driver-level safety.

Drives the differential-drive robot of Sharma & How, "Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways",
with the same ``RobotBackend`` interface as the simulator, so the planner,
stream and dashboard run unchanged. The robot's pose comes from wheel odometry;
the hallway, humans and sensors come from the ``backend.SimulatedWorld`` it is
given (hardware-in-the-loop; ``app`` builds it from the simulator).

Protocol use (ODrive 0.5.x CAN Simple):

- start: wait for both nodes' heartbeats, ``Set_Controller_Mode`` (velocity
  control, passthrough), ``Set_Axis_State`` CLOSED_LOOP_CONTROL;
- ``send``: ``Set_Input_Vel`` to both nodes at once; a motor-loop thread then
  repeats the latest setpoint every tick (50 Hz by default) for at most
  ``setpoint_hold_s``, then sends zero. It is a plain loop, never
  ``bus.send_periodic``: if it stalls the bus goes silent and the drives'
  watchdogs stop the motors;
- heartbeats and encoder estimates arrive through a python-can ``Notifier``;
- ``Clear_Errors`` only from ``reset_faults()``, the explicit operator reset;
- IDLE on stop, close and every fault.

Safety layers (see ``drivers.faults``), all latched until ``reset_faults()``:
heartbeat loss for more than ``heartbeat_loss_periods`` periods, any axis
error, a node leaving closed loop, ``CanOperationError`` on send. The
wheel-speed limit is applied to every setpoint, scaling both wheels so the
curvature is kept.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import can

from backend import (
    BackendInitError,
    DriveState,
    DriveStatus,
    MotorFault,
    RobotBackend,
    SimulatedWorld,
)
from drivers import cansimple as cs
from drivers.cansimple import AxisState
from drivers.fake_odrive import FakeOdrive, FakeOdriveConfig
from drivers.faults import BusFault, Fault, FaultKind, fault_error
from drivers.kinematics import (
    MotorSpeeds,
    command_to_motors,
    motors_to_wheels,
    wheels_to_twist,
)
from drivers.odrive_config import OdriveConfig, config_from_settings
from drivers.odrive_link import DriveListener, NodeReport
from drivers.world import OpenFloorWorld, WorldView
from planner.state import Command, Observation, RobotState

_ZERO = MotorSpeeds(0.0, 0.0)


class OdriveBackend(WorldView, RobotBackend):
    """Two ODrive axes as a ``RobotBackend`` (see the module docstring).

    Args:
        config: bus, nodes, geometry and safety timing.
        world: the simulated surroundings; an empty open floor when None.
        bus_kwargs: extra interface-specific ``can.Bus`` arguments (e.g. ``port``).
    """

    name = "can"
    uses_world = True

    def __init__(
        self,
        config: OdriveConfig | None = None,
        world: SimulatedWorld | None = None,
        bus_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.config = config or OdriveConfig()
        self._bus_kwargs = dict(bus_kwargs or {})
        self._world: SimulatedWorld = world if world is not None else OpenFloorWorld()
        self._wake = threading.Event()
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._link = DriveListener(
            self.config.left_node, self.config.right_node, self.config.geometry, self._wake
        )
        self._bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None
        self._fake: FakeOdrive | None = None
        self._loop: threading.Thread | None = None
        self._start_pose = RobotState(0.0, 0.0, 0.0)
        # guarded by _lock
        self._faults: list[Fault] = []
        self._monitoring = False
        self._driving = False
        self._enabled = False
        self._stopped = True
        self._setpoint = _ZERO
        self._setpoint_at = 0.0
        self._frames_sent = 0
        self._send_errors = 0
        self._ticks: deque[float] = deque(maxlen=4096)
        self._priority_note = "not started"

    @classmethod
    def from_settings(cls, settings: Any, world: SimulatedWorld | None = None) -> OdriveBackend:
        """Build from the app's settings (``PEEKPASS_*`` names, see ``app.settings``).

        Args:
            settings: the app's settings (see ``config_from_settings``).
            world: the simulated surroundings; an empty open floor when None.

        Raises: ValueError for inconsistent settings.
        """
        return cls(config=config_from_settings(settings), world=world)

    # -- lifecycle hooks ---------------------------------------------------
    def _start(self) -> None:
        """Open the bus, find both nodes, enter closed loop.

        Raises: BackendInitError when the bus cannot be opened, a node sends no
        heartbeat, or a node does not enter closed-loop control. A node that
        reports an axis error at start leaves the backend started but faulted.
        """
        cfg = self.config
        try:
            if cfg.fake_odrive:
                self._fake = FakeOdrive(
                    cfg.channel,
                    (cfg.left_node, cfg.right_node),
                    FakeOdriveConfig(
                        heartbeat_period_s=cfg.heartbeat_period_s,
                        watchdog_timeout_s=cfg.fake_watchdog_s,
                    ),
                )
                self._fake.start()
            self._bus = can.Bus(
                interface=cfg.interface,
                channel=cfg.channel,
                bitrate=cfg.bitrate,
                receive_own_messages=False,
                can_filters=self._link.filters(),
                **self._bus_kwargs,
            )
            self._notifier = can.Notifier(self._bus, [self._link], timeout=0.05)
            if not self._wait_for(lambda: all(r.heartbeats for r in self._reports())):
                missing = [f"node {r.node_id}" for r in self._reports() if not r.heartbeats]
                raise BackendInitError(
                    f"no heartbeat from {', '.join(missing)} on {cfg.interface}:{cfg.channel} "
                    f"within {cfg.startup_timeout_s} s"
                )
            self._start_pose = self._world.observe().robot
            with self._lock:
                self._monitoring = True
                self._check_health(time.monotonic())
                faulted = bool(self._faults)
            self._loop = threading.Thread(
                target=self._motor_loop, name="odrive-motor-loop", daemon=True
            )
            self._loop.start()
            if not faulted:
                self._enable()
        except BackendInitError:
            self._teardown()
            raise
        except MotorFault as exc:
            self._teardown()
            raise BackendInitError(str(exc)) from exc
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            self._teardown()
            raise BackendInitError(
                f"cannot open CAN bus {cfg.interface}:{cfg.channel}: {exc}"
            ) from exc

    def _close(self) -> None:
        self._teardown()
        self._world.close()

    def _teardown(self) -> None:
        self._halt.set()
        self._wake.set()
        if self._loop is not None:
            self._loop.join(timeout=1.0)
            self._loop = None
        with self._lock:
            driving, self._driving, self._enabled = self._driving, False, False
        if driving and self._bus is not None:
            self._stop_drives()
        if self._notifier is not None:
            self._notifier.stop(timeout=1.0)
            self._notifier = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        if self._fake is not None:
            self._fake.stop()
            self._fake = None

    # -- per-tick hooks ----------------------------------------------------
    def _observe(self) -> Observation:
        with self._link.lock:
            odom = self._link.odometry
            motors = MotorSpeeds(self._link.left.vel_turns_s, self._link.right.vel_turns_s)
            twist = wheels_to_twist(
                motors_to_wheels(motors, self.config.geometry), self.config.geometry
            )
            state = odom.pose_in(self._start_pose, twist)
        self._world.set_robot_state(state)
        obs = self._world.observe()
        v_limit = self.config.geometry.max_wheel_speed_mps
        return dataclasses.replace(obs, robot=state, v_max_mps=min(obs.v_max_mps, v_limit))

    def _send(self, command: Command) -> None:
        """Set the wheel velocities now (saturated at the wheel-speed limit).

        Raises: HeartbeatLost, AxisErrorFault or BusFault (all ``MotorFault``)
        while a fault is latched, unless the command is a stop; BusFault when
        the frames cannot be sent.
        """
        motors = command_to_motors(command, self.config.geometry)
        stop = motors.left_turns_s == 0.0 and motors.right_turns_s == 0.0
        with self._lock:
            faults = tuple(self._faults)
            driving = self._driving
            if not faults:
                self._setpoint = motors
                self._setpoint_at = time.monotonic()
        if faults:
            if stop:
                self._forward_command(Command.stop())
                return
            raise fault_error(faults)
        if driving:
            self._transmit(motors)
        geom = self.config.geometry
        self._forward_command(wheels_to_twist(motors_to_wheels(motors, geom), geom))

    def _advance(self, dt_s: float) -> None:
        self._world.advance(dt_s)

    def reset(
        self,
        scenario: str | None = None,
        seed: int | None = None,
        human_speed: float | None = None,
        width_m: float | None = None,
        density: float | None = None,
    ) -> None:
        """Restart the simulated world's episode around the robot.

        The robot stays where it is; the world's start pose is mapped onto its
        current pose, so odometry continues from the scenario's start.
        The arguments go to the world's ``reset``.
        Raises: BackendNotSupported when there is no simulated world.
        """
        self._require_open()
        self._world.reset(
            scenario=scenario, seed=seed, human_speed=human_speed, width_m=width_m, density=density
        )
        start = self._world.observe().robot
        with self._link.lock:
            self._link.odometry.reset()
            self._start_pose = start

    def _status(self) -> DriveStatus:
        now = time.monotonic()
        with self._lock:
            self._check_health(now)
            faults = tuple(f.reason for f in self._faults)
            enabled = self._enabled
            setpoint = self._setpoint
            ticks = list(self._ticks)[-100:]
            sent, errors = self._frames_sent, self._send_errors
        with self._link.lock:
            reports = {
                "left": dataclasses.replace(self._link.left),
                "right": dataclasses.replace(self._link.right),
            }
            error_frames = self._link.error_frames
        rate = (
            (len(ticks) - 1) / (ticks[-1] - ticks[0])
            if len(ticks) > 2 and ticks[-1] > ticks[0]
            else 0.0
        )
        details: dict[str, Any] = {
            "interface": f"{self.config.interface}:{self.config.channel}",
            "fake_odrive": self.config.fake_odrive,
            "motor_loop_hz": round(rate, 2),
            "motor_loop_scheduling": self._priority_note,
            "frames_sent": sent,
            "send_errors": errors,
            "error_frames": error_frames,
            "setpoint_turns_s": {"left": setpoint.left_turns_s, "right": setpoint.right_turns_s},
        }
        for side, rep in reports.items():
            age = rep.heartbeat_age_s(now)
            details[side] = {
                "node_id": rep.node_id,
                "heartbeat_age_s": round(age, 4) if math.isfinite(age) else None,
                "axis_state": cs.state_name(rep.axis_state),
                "axis_error": cs.describe_axis_error(rep.axis_error),
                "vel_turns_s": rep.vel_turns_s,
            }
        state = DriveState.FAULT if faults else (DriveState.READY if enabled else DriveState.IDLE)
        return DriveStatus(state=state, faults=faults, details=details)

    def _reset_faults(self) -> None:
        """Operator reset: ``Clear_Errors`` on both nodes, then closed loop again.

        Raises: MotorFault (an ``AxisErrorFault`` or ``HeartbeatLost``) when the
        cause is still there; BusFault when the frames cannot be sent.
        """
        with self._lock:
            if not self._faults and self._enabled:
                return
        cleared_at = time.monotonic()
        for node in self._nodes():
            self._send_frame(cs.clear_errors(node))

        def healthy() -> bool:
            return all(
                r.heartbeat_at_s is not None and r.heartbeat_at_s > cleared_at and r.axis_error == 0
                for r in self._reports()
            )

        if not self._wait_for(healthy):
            with self._lock:
                self._check_health(time.monotonic())
                faults = tuple(self._faults)
            raise (
                fault_error(faults)
                if faults
                else MotorFault("reset: drives did not clear their errors")
            )
        with self._lock:
            self._faults.clear()
            self._stopped = False
            self._setpoint, self._setpoint_at = _ZERO, time.monotonic()
        self._enable()

    # -- drive control -----------------------------------------------------
    def _enable(self) -> None:
        """Velocity control, zero setpoint, closed loop; wait until both nodes confirm.

        Raises: AxisErrorFault if a node does not reach closed loop; BusFault.
        """
        requested_at = time.monotonic()
        with self._lock:
            self._setpoint, self._setpoint_at = _ZERO, requested_at
            self._driving, self._enabled, self._stopped = True, False, False
        for node in self._nodes():
            self._send_frame(
                cs.set_controller_mode(
                    node, cs.ControlMode.VELOCITY_CONTROL, cs.InputMode.PASSTHROUGH
                )
            )
            self._send_frame(cs.set_input_vel(node, 0.0))
        for node in self._nodes():
            self._send_frame(cs.set_axis_state(node, AxisState.CLOSED_LOOP_CONTROL))

        def closed() -> bool:
            return all(
                r.heartbeat_at_s is not None
                and r.heartbeat_at_s > requested_at
                and r.axis_state == AxisState.CLOSED_LOOP_CONTROL
                for r in self._reports()
            )

        if self._wait_for(closed):
            with self._lock:
                self._enabled = True
            return
        now = time.monotonic()
        with self._lock:
            for side, rep in zip(("left", "right"), self._reports(), strict=True):
                if rep.axis_state != AxisState.CLOSED_LOOP_CONTROL:
                    self._latch(
                        FaultKind.LEFT_CLOSED_LOOP,
                        side,
                        f"{side} node {rep.node_id} did not enter closed loop "
                        f"(state {cs.state_name(rep.axis_state)})",
                        now,
                    )
            self._check_health(now)
            faults = tuple(self._faults)
        raise fault_error(faults)

    def _motor_loop(self) -> None:
        self._raise_priority()
        period = 1.0 / self.config.motor_rate_hz
        next_tick = time.monotonic()
        while not self._halt.is_set():
            self._wake.wait(timeout=max(0.0, next_tick - time.monotonic()))
            self._wake.clear()
            if self._halt.is_set():
                return
            now = time.monotonic()
            due = now >= next_tick
            if due:
                next_tick = max(next_tick + period, now)
            self._tick(now, send_velocity=due)

    def _raise_priority(self) -> None:
        """Real-time scheduling for this (the motor-loop) thread when configured."""
        priority = self.config.motor_thread_priority
        if priority <= 0:
            self._priority_note = "default"
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            self._priority_note = f"SCHED_FIFO {priority}"
        except (AttributeError, OSError) as exc:
            self._priority_note = f"default (SCHED_FIFO refused: {exc})"

    def _tick(self, now: float, send_velocity: bool) -> None:
        with self._lock:
            self._check_health(now)
            faulted = bool(self._faults)
            stop_now = faulted and not self._stopped and self._driving
            if stop_now:
                self._stopped = True
            driving = self._driving and not faulted
            fresh = now - self._setpoint_at <= self.config.setpoint_hold_s
            setpoint = self._setpoint if fresh else _ZERO
            if send_velocity and driving:
                self._ticks.append(now)
        if stop_now:
            self._stop_drives()
        elif send_velocity and driving:
            try:
                self._transmit(setpoint)
            except BusFault:
                self._wake.set()  # stop on the next pass

    def _check_health(self, now: float) -> None:
        """Latch faults from what the nodes last reported (call with ``_lock`` held)."""
        if not self._monitoring:
            return
        timeout = self.config.heartbeat_timeout_s
        with self._link.lock:
            reports = [
                ("left", dataclasses.replace(self._link.left)),
                ("right", dataclasses.replace(self._link.right)),
            ]
        for side, rep in reports:
            age = rep.heartbeat_age_s(now)
            if age > timeout:
                self._latch(
                    FaultKind.HEARTBEAT_LOST,
                    side,
                    f"{side} node {rep.node_id}: no heartbeat for {age:.3f} s "
                    f"(> {self.config.heartbeat_loss_periods:g} periods of "
                    f"{self.config.heartbeat_period_s:g} s)",
                    now,
                )
            if rep.axis_error:
                self._latch(
                    FaultKind.AXIS_ERROR,
                    side,
                    f"{side} node {rep.node_id}: axis error "
                    f"{cs.describe_axis_error(rep.axis_error)}",
                    now,
                )
            elif self._enabled and rep.axis_state != AxisState.CLOSED_LOOP_CONTROL:
                self._latch(
                    FaultKind.LEFT_CLOSED_LOOP,
                    side,
                    f"{side} node {rep.node_id} left closed loop "
                    f"(state {cs.state_name(rep.axis_state)})",
                    now,
                )

    def _latch(self, kind: FaultKind, side: str, reason: str, now: float) -> None:
        if any(f.kind == kind and f.side == side for f in self._faults):
            return
        self._faults.append(Fault(kind=kind, side=side, reason=reason, at_s=now))
        self._enabled = False
        self._setpoint = _ZERO  # nothing from before the fault survives a reset
        self._wake.set()

    def _stop_drives(self) -> None:
        """Zero velocity, then IDLE, on both nodes; best effort, never raises."""
        for frame in [cs.set_input_vel(n, 0.0) for n in self._nodes()] + [
            cs.set_axis_state(n, AxisState.IDLE) for n in self._nodes()
        ]:
            try:
                self._send_frame(frame)
            except BusFault:
                pass

    def _transmit(self, motors: MotorSpeeds) -> None:
        """``Set_Input_Vel`` to both nodes, back to back. Raises: BusFault."""
        cfg = self.config
        self._send_frames(
            cs.set_input_vel(cfg.left_node, motors.left_turns_s),
            cs.set_input_vel(cfg.right_node, motors.right_turns_s),
        )

    def _send_frame(self, frame: can.Message) -> None:
        """Send one frame. Raises: BusFault (latched) on ``can.CanOperationError``."""
        self._send_frames(frame)

    def _send_frames(self, *frames: can.Message) -> None:
        """Send frames in order under one lock. Raises: BusFault (latched) on ``can.CanError``."""
        bus = self._bus
        if bus is None:
            raise BusFault(())
        sent = 0
        try:
            with self._send_lock:
                for frame in frames:
                    bus.send(frame, timeout=self.config.send_timeout_s)
                    sent += 1
        except can.CanError as exc:
            now = time.monotonic()
            with self._lock:
                self._frames_sent += sent
                self._send_errors += 1
                self._latch(FaultKind.BUS_ERROR, "bus", f"CAN send failed: {exc}", now)
                faults = tuple(self._faults)
            raise BusFault(faults) from exc
        with self._lock:
            self._frames_sent += sent

    # -- helpers -----------------------------------------------------------
    def _nodes(self) -> tuple[int, int]:
        return self.config.left_node, self.config.right_node

    def _reports(self) -> tuple[NodeReport, NodeReport]:
        with self._link.lock:
            return dataclasses.replace(self._link.left), dataclasses.replace(self._link.right)

    def _wait_for(self, condition: Callable[[], bool]) -> bool:
        deadline = time.monotonic() + self.config.startup_timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.005)
        return condition()

    def motor_loop_ticks(self) -> tuple[float, ...]:
        """Monotonic times [s] of the motor loop's recent velocity ticks (up to 4096)."""
        with self._lock:
            return tuple(self._ticks)

    @property
    def fake(self) -> FakeOdrive | None:
        """The in-process fake nodes when ``fake_odrive`` is set (for tests and demos)."""
        return self._fake
