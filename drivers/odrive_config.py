"""Configuration of the ODrive CAN drive: bus, nodes, geometry and safety timing.

For the CAN backend (``drivers.odrive``) of the differential-drive robot that
runs the planner of Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways". ``OdriveConfig`` is
checked on construction; ``config_from_settings`` maps the app's
``PEEKPASS_*`` settings onto it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from drivers import cansimple as cs
from drivers.kinematics import DiffDriveGeometry


@dataclass(frozen=True)
class OdriveConfig:
    """How to reach the drives and how strictly to watch them.

    Attributes:
        interface: python-can interface (``socketcan``, ``virtual``, ...).
        channel: python-can channel (``can0``, or a virtual channel name).
        bitrate: CAN bitrate [bit/s] (ignored by the virtual interface).
        left_node: node id of the left wheel's axis.
        right_node: node id of the right wheel's axis.
        geometry: wheels, gearing, mounting signs and the wheel-speed limit.
        heartbeat_period_s: the drives' configured heartbeat period [s].
        heartbeat_loss_periods: silence longer than this many periods is a fault.
        motor_rate_hz: rate of the motor loop that repeats the setpoint [Hz].
        setpoint_hold_s: the loop repeats a setpoint at most this long, then sends zero [s].
        send_timeout_s: how long one frame may wait for room on the bus [s].
        startup_timeout_s: time allowed for heartbeats and state changes at start and reset [s].
        fake_odrive: start fake ODrive nodes in-process on the (virtual) channel.
        fake_watchdog_s: watchdog timeout of the fake nodes [s].
        motor_thread_priority: SCHED_FIFO priority (1..99) for the motor-loop
            thread on Linux, 0 to leave it at the default policy. Needs
            CAP_SYS_NICE; when refused, the loop runs at normal priority and
            ``status()`` says so.
    """

    interface: str = "virtual"
    channel: str = "peekpass"
    bitrate: int = 500_000
    left_node: int = 0
    right_node: int = 1
    geometry: DiffDriveGeometry = field(default_factory=DiffDriveGeometry)
    heartbeat_period_s: float = 0.1
    heartbeat_loss_periods: float = 3.0
    motor_rate_hz: float = 50.0
    setpoint_hold_s: float = 0.5
    send_timeout_s: float = 0.005
    startup_timeout_s: float = 1.0
    fake_odrive: bool = False
    fake_watchdog_s: float = 0.2
    motor_thread_priority: int = 0

    def __post_init__(self) -> None:
        if self.left_node == self.right_node:
            raise ValueError("left and right node ids must differ")
        for node in (self.left_node, self.right_node):
            if not 0 <= node <= cs.MAX_NODE_ID:
                raise ValueError(f"node ids must be in 0..{cs.MAX_NODE_ID}, got {node}")
        for name in (
            "heartbeat_period_s",
            "heartbeat_loss_periods",
            "motor_rate_hz",
            "setpoint_hold_s",
            "startup_timeout_s",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0")
        if not 0 <= self.motor_thread_priority <= 99:
            raise ValueError("motor_thread_priority must be in 0..99")
        if self.fake_odrive and self.interface != "virtual":
            raise ValueError("fake ODrive nodes need the virtual interface")

    @property
    def heartbeat_timeout_s(self) -> float:
        """Silence after which a node counts as lost [s]."""
        return self.heartbeat_loss_periods * self.heartbeat_period_s


def config_from_settings(settings: Any) -> OdriveConfig:
    """The drive configuration from the app's settings (attribute names of ``app.settings``).

    Optional attributes: ``max_motor_turns_s`` (wheel-speed limit) and
    ``motor_thread_priority``. Raises: ValueError for inconsistent values.
    """
    geometry = DiffDriveGeometry(
        wheel_radius_m=settings.wheel_radius_m,
        track_width_m=settings.track_width_m,
        gear_ratio=settings.gear_ratio,
        left_sign=int(settings.left_sign),
        right_sign=int(settings.right_sign),
        max_motor_turns_s=getattr(
            settings, "max_motor_turns_s", DiffDriveGeometry.max_motor_turns_s
        ),
    )
    fake = bool(getattr(settings, "fake_odrive", False))
    return OdriveConfig(
        interface="virtual" if fake else settings.can_interface,
        channel=settings.can_channel,
        bitrate=settings.can_bitrate,
        left_node=settings.odrive_left_node,
        right_node=settings.odrive_right_node,
        geometry=geometry,
        fake_odrive=fake,
        motor_thread_priority=int(getattr(settings, "motor_thread_priority", 0)),
    )
