"""What the ODrive nodes report, gathered by a python-can ``Listener``.

Part of the CAN drive for the robot of Sharma & How, "Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways".
A ``can.Notifier`` thread feeds ``DriveListener`` every received frame; it
keeps, per node, the last heartbeat (time, axis error, axis state) and the last
encoder estimates, and integrates wheel odometry on every encoder frame. It
never sends: reacting to what it sees is the drive's motor loop's job, which it
wakes at once when a heartbeat carries an axis error.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import can

from drivers import cansimple as cs
from drivers.kinematics import DiffDriveGeometry, MotorSpeeds, Odometry


@dataclass
class NodeReport:
    """The latest frames from one node (times are ``time.monotonic()`` [s]).

    Attributes:
        node_id: CAN node id.
        heartbeat_at_s: receipt time of the last heartbeat, or None before the first.
        heartbeats: heartbeats received.
        axis_error: axis error bits of the last heartbeat.
        axis_state: axis state of the last heartbeat.
        pos_turns: last motor position estimate [turn].
        vel_turns_s: last motor velocity estimate [turn/s].
        encoder_at_s: receipt time of the last encoder estimate, or None.
    """

    node_id: int
    heartbeat_at_s: float | None = None
    heartbeats: int = 0
    axis_error: int = 0
    axis_state: int = int(cs.AxisState.UNDEFINED)
    pos_turns: float = math.nan
    vel_turns_s: float = 0.0
    encoder_at_s: float | None = None

    def heartbeat_age_s(self, now: float) -> float:
        """Seconds since the last heartbeat (infinite before the first)."""
        return math.inf if self.heartbeat_at_s is None else now - self.heartbeat_at_s


class DriveListener(can.Listener):
    """Collects heartbeats and encoder estimates of the left and right nodes.

    Args:
        left_node: node id of the left wheel's axis.
        right_node: node id of the right wheel's axis.
        geometry: wheel geometry for odometry.
        wake: set whenever a heartbeat reports an axis error.
    """

    def __init__(
        self,
        left_node: int,
        right_node: int,
        geometry: DiffDriveGeometry,
        wake: threading.Event,
    ) -> None:
        self.lock = threading.Lock()
        self.left = NodeReport(left_node)
        self.right = NodeReport(right_node)
        self.odometry = Odometry(geometry)
        self._geometry = geometry
        self._wake = wake
        self._by_node = {left_node: self.left, right_node: self.right}
        #: CAN error frames received (bus trouble reported by a controller), never read as data
        self.error_frames = 0

    def filters(self) -> list[can.typechecking.CanFilter]:
        """python-can filters passing only what the nodes send to the host."""
        ids = [
            cs.arbitration_id(node, cmd)
            for node in self._by_node
            for cmd in (cs.CmdId.HEARTBEAT, cs.CmdId.GET_ENCODER_ESTIMATES)
        ]
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame:  # its id and data describe the error, not a node's report
            with self.lock:
                self.error_frames += 1
            return
        if msg.is_extended_id or msg.is_remote_frame:
            return
        node, cmd = cs.split_id(msg.arbitration_id)
        report = self._by_node.get(node)
        if report is None:
            return
        now = time.monotonic()
        try:
            if cmd == cs.CmdId.HEARTBEAT:
                beat = cs.decode_heartbeat(msg)
                with self.lock:
                    report.heartbeat_at_s = now
                    report.heartbeats += 1
                    report.axis_error = beat.axis_error
                    report.axis_state = beat.axis_state
                if beat.axis_error:
                    self._wake.set()
            elif cmd == cs.CmdId.GET_ENCODER_ESTIMATES:
                est = cs.decode_encoder_estimates(msg)
                with self.lock:
                    report.pos_turns = est.pos_turns
                    report.vel_turns_s = est.vel_turns_s
                    report.encoder_at_s = now
                    self.odometry.update(self.left.pos_turns, self.right.pos_turns)
        except cs.FrameError:
            return

    def motor_speeds(self) -> MotorSpeeds:
        """Latest velocity estimates of both motors [turn/s]."""
        with self.lock:
            return MotorSpeeds(self.left.vel_turns_s, self.right.vel_turns_s)

    def on_error(self, exc: Exception) -> None:
        """Errors while receiving surface through the missing heartbeats; nothing to do here."""
