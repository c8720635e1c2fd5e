"""A fake ODrive: answers CAN Simple on a python-can bus like the firmware does.

Stands in for the ODrive controllers of the differential-drive robot of Sharma
& How, "Look Before You Leap: Socially Acceptable High-Speed Ground Robot
Navigation in Crowded Hallways", so the app and the tests run with no hardware.
Behaviour follows the ODrive 0.5.x firmware documentation:

- each axis broadcasts ``Heartbeat`` (axis error, axis state) and
  ``Get_Encoder_Estimates`` (position, velocity) at configurable rates;
- ``Set_Axis_State`` moves between IDLE and CLOSED_LOOP_CONTROL; a request for
  closed loop is refused (and INVALID_STATE raised) while an error is active;
- ``Set_Controller_Mode`` and ``Set_Input_Vel`` set the velocity setpoint, which
  the motor follows with a first-order response (time constant ``tau``);
- every frame addressed to an axis feeds its watchdog; in closed loop, a
  watchdog older than ``watchdog_timeout_s`` raises WATCHDOG_TIMER_EXPIRED and
  drops to IDLE; any axis error drops to IDLE and stays until ``Clear_Errors``;
- outside closed loop the motor coasts down with the same time constant.

Fault injection for tests: stop an axis's heartbeats, raise an axis error, drop
a fraction of frames, and jam the bus so that senders' ``send`` raises
``can.CanOperationError`` (a receiver whose queue is full, as a bus with no
acknowledging node would refuse frames).
"""

from __future__ import annotations

import math
import random
import threading
import time
from collections import deque
from dataclasses import dataclass, replace
from types import TracebackType
from typing import Any

import can

from drivers import cansimple as cs
from drivers.cansimple import AxisError, AxisState, CmdId


@dataclass(frozen=True)
class FakeOdriveConfig:
    """Rates and dynamics of the fake axes.

    Attributes:
        heartbeat_period_s: heartbeat interval [s] (firmware default 0.1).
        encoder_period_s: encoder-estimate interval [s] (firmware default 0.01).
        velocity_tau_s: time constant of the velocity response [s].
        watchdog_timeout_s: closed-loop watchdog [s]; 0 disables it.
        send_timeout_s: how long the fake waits on a full bus before giving up a frame [s].
    """

    heartbeat_period_s: float = 0.1
    encoder_period_s: float = 0.01
    velocity_tau_s: float = 0.05
    watchdog_timeout_s: float = 0.2
    send_timeout_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("heartbeat_period_s", "encoder_period_s", "velocity_tau_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0")
        if self.watchdog_timeout_s < 0.0:
            raise ValueError("watchdog_timeout_s must be >= 0")


@dataclass(frozen=True)
class AxisSnapshot:
    """What one fake axis is doing, for tests.

    Attributes:
        node_id: CAN node id.
        state: current axis state.
        error: active axis error bits.
        control_mode: last control mode set.
        vel_setpoint_turns_s: last accepted ``Set_Input_Vel`` [turn/s].
        vel_turns_s: motor velocity [turn/s].
        pos_turns: motor position [turn].
        input_vel_frames: ``Set_Input_Vel`` frames received.
        clear_errors_frames: ``Clear_Errors`` frames received.
    """

    node_id: int
    state: AxisState
    error: int
    control_mode: int
    vel_setpoint_turns_s: float
    vel_turns_s: float
    pos_turns: float
    input_vel_frames: int
    clear_errors_frames: int


class _Axis:
    """Firmware-like state of one axis (guarded by the owner's lock)."""

    def __init__(self, node_id: int, now: float) -> None:
        self.snap = AxisSnapshot(
            node_id=node_id,
            state=AxisState.IDLE,
            error=0,
            control_mode=int(cs.ControlMode.VELOCITY_CONTROL),
            vel_setpoint_turns_s=0.0,
            vel_turns_s=0.0,
            pos_turns=0.0,
            input_vel_frames=0,
            clear_errors_frames=0,
        )
        self.last_feed = now
        self.heartbeats = True
        self.next_heartbeat = now
        self.next_encoder = now

    def set(self, **changes: object) -> None:
        self.snap = replace(self.snap, **changes)  # type: ignore[arg-type]

    def fault(self, error: AxisError) -> None:
        self.set(error=self.snap.error | int(error), state=AxisState.IDLE)


class FakeOdrive:
    """One or more fake ODrive axes on a python-can bus, served by one thread.

    Use as a context manager, or call ``start()``/``stop()``.
    """

    def __init__(
        self,
        channel: str,
        node_ids: tuple[int, ...] = (0, 1),
        config: FakeOdriveConfig | None = None,
        interface: str = "virtual",
        seed: int = 0,
        **bus_kwargs: Any,
    ) -> None:
        self.channel = channel
        self.interface = interface
        self._bus_kwargs = bus_kwargs
        self.config = config or FakeOdriveConfig()
        now = time.monotonic()
        self._axes = {node: _Axis(node, now) for node in node_ids}
        self._lock = threading.Lock()
        self._rng = random.Random(seed)
        self._drop_probability = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bus: can.BusABC | None = None
        self._jam: can.BusABC | None = None
        self._last_physics = now
        self._input_vel_log: deque[tuple[float, int, float]] = deque(maxlen=8192)

    # -- lifecycle ---------------------------------------------------------
    def start(self) -> None:
        """Open the bus and start answering. Idempotent."""
        if self._thread is not None:
            return
        self._bus = can.Bus(
            interface=self.interface,
            channel=self.channel,
            receive_own_messages=False,
            **self._bus_kwargs,
        )
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="fake-odrive", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and release the bus. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.unjam_bus()
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> FakeOdrive:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # -- inspection --------------------------------------------------------
    def axis(self, node_id: int) -> AxisSnapshot:
        """The current state of one axis."""
        with self._lock:
            return self._axes[node_id].snap

    def input_vel_log(self) -> list[tuple[float, int, float]]:
        """``(monotonic time [s], node, velocity [turn/s])`` of the last 8192 ``Set_Input_Vel`` received."""
        with self._lock:
            return list(self._input_vel_log)

    # -- fault injection ---------------------------------------------------
    def stop_heartbeats(self, node_id: int) -> None:
        """The axis stops sending heartbeats (it keeps obeying commands)."""
        with self._lock:
            self._axes[node_id].heartbeats = False

    def resume_heartbeats(self, node_id: int) -> None:
        """The axis sends heartbeats again."""
        with self._lock:
            self._axes[node_id].heartbeats = True

    def raise_axis_error(self, node_id: int, error: AxisError = AxisError.MOTOR_FAILED) -> None:
        """Set an axis error as the firmware would: the axis drops to IDLE."""
        with self._lock:
            self._axes[node_id].fault(error)

    def drop_frames(self, probability: float) -> None:
        """Lose each received and each sent frame with ``probability`` (0 stops dropping)."""
        if not 0.0 <= probability <= 1.0:
            raise ValueError("probability must be in [0, 1]")
        with self._lock:
            self._drop_probability = probability

    def jam_bus(self) -> None:
        """Make every sender's ``send`` on this channel raise ``can.CanOperationError``.

        A receiver with a one-frame queue that is never read joins the virtual
        channel; once the next frame on the bus fills it (within one encoder
        period), python-can's virtual bus refuses every further frame (after
        the sender's send timeout) with CanOperationError. Other receivers still
        get the frames.
        """
        if self._jam is None:
            self._jam = can.Bus(interface="virtual", channel=self.channel, rx_queue_size=1)

    def unjam_bus(self) -> None:
        """Remove the jam: sends succeed again."""
        if self._jam is not None:
            self._jam.shutdown()
            self._jam = None

    # -- the firmware loop ---------------------------------------------------
    def _run(self) -> None:
        assert self._bus is not None
        bus = self._bus
        while not self._stop.is_set():
            now = time.monotonic()
            with self._lock:
                due = min(min(a.next_heartbeat, a.next_encoder) for a in self._axes.values())
            try:
                msg = bus.recv(timeout=max(0.0, due - now))
            except can.CanError:
                break
            now = time.monotonic()
            out: list[can.Message] = []
            with self._lock:
                self._integrate(now)
                if msg is not None and not self._dropped():
                    self._handle(msg, now)
                self._watchdogs(now)
                out = self._due_frames(now)
            for frame in out:
                if self._dropped():
                    continue
                try:
                    bus.send(frame, timeout=self.config.send_timeout_s)
                except can.CanError:
                    pass  # a jammed bus refuses our frames too

    def _dropped(self) -> bool:
        return self._drop_probability > 0.0 and self._rng.random() < self._drop_probability

    def _integrate(self, now: float) -> None:
        dt = now - self._last_physics
        self._last_physics = now
        if dt <= 0.0:
            return
        decay = math.exp(-dt / self.config.velocity_tau_s)
        for axis in self._axes.values():
            snap = axis.snap
            closed = snap.state == AxisState.CLOSED_LOOP_CONTROL
            target = snap.vel_setpoint_turns_s if closed else 0.0
            vel = target + (snap.vel_turns_s - target) * decay
            # exact position of the first-order response over dt
            pos = (
                snap.pos_turns
                + target * dt
                + (snap.vel_turns_s - target) * self.config.velocity_tau_s * (1.0 - decay)
            )
            axis.set(vel_turns_s=vel, pos_turns=pos)

    def _handle(self, msg: can.Message, now: float) -> None:
        if msg.is_extended_id or msg.is_remote_frame:
            return
        node, cmd = cs.split_id(msg.arbitration_id)
        axis = self._axes.get(node)
        if axis is None:
            return
        axis.last_feed = now
        try:
            if cmd == CmdId.SET_INPUT_VEL:
                vel, _torque = cs.decode_set_input_vel(msg)
                axis.set(input_vel_frames=axis.snap.input_vel_frames + 1)
                self._input_vel_log.append((now, node, vel))
                if math.isfinite(vel):
                    axis.set(vel_setpoint_turns_s=vel)
            elif cmd == CmdId.SET_AXIS_STATE:
                self._request_state(axis, cs.decode_set_axis_state(msg))
            elif cmd == CmdId.SET_CONTROLLER_MODE:
                control, _input_mode = cs.decode_set_controller_mode(msg)
                axis.set(control_mode=control)
            elif cmd == CmdId.CLEAR_ERRORS:
                axis.set(error=0, clear_errors_frames=axis.snap.clear_errors_frames + 1)
            elif cmd == CmdId.ESTOP:
                axis.fault(AxisError.ESTOP_REQUESTED)
        except cs.FrameError:
            return

    @staticmethod
    def _request_state(axis: _Axis, requested: int) -> None:
        if requested == AxisState.IDLE:
            axis.set(state=AxisState.IDLE)
        elif requested == AxisState.CLOSED_LOOP_CONTROL:
            if axis.snap.error:
                axis.set(error=axis.snap.error | int(AxisError.INVALID_STATE))
            else:
                axis.set(state=AxisState.CLOSED_LOOP_CONTROL)  # input_vel is kept
        else:
            axis.fault(AxisError.INVALID_STATE)  # calibration is not modelled

    def _watchdogs(self, now: float) -> None:
        timeout = self.config.watchdog_timeout_s
        if timeout <= 0.0:
            return
        for axis in self._axes.values():
            closed = axis.snap.state == AxisState.CLOSED_LOOP_CONTROL
            if closed and now - axis.last_feed > timeout:
                axis.fault(AxisError.WATCHDOG_TIMER_EXPIRED)

    def _due_frames(self, now: float) -> list[can.Message]:
        out = []
        cfg = self.config
        for node, axis in self._axes.items():
            if now >= axis.next_heartbeat:
                axis.next_heartbeat = max(axis.next_heartbeat + cfg.heartbeat_period_s, now)
                if axis.heartbeats:
                    out.append(cs.heartbeat(node, axis.snap.error, axis.snap.state))
            if now >= axis.next_encoder:
                axis.next_encoder = max(axis.next_encoder + cfg.encoder_period_s, now)
                out.append(cs.encoder_estimates(node, axis.snap.pos_turns, axis.snap.vel_turns_s))
        return out
