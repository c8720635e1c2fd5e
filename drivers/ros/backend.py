"""``RosBackend``: a ROS 2 robot over rosbridge v2, with holds like the CAN drive's.

The robot runs ``rosbridge_server``; ``roslibpy`` (its asyncio transport)
connects to it. The backend subscribes the laser scan and odometry (and, when
configured, person tracks and a map), builds each tick's ``Observation`` with
``drivers.ros.observation.ObservationBuilder`` (people from the tracks topic,
else from the lidar tracker on the scans, ``drivers.ros.people``, unless
``RosConfig.people`` is ``"none"``) and publishes the governed
twist on ``/cmd_vel`` once per ``send`` (the app's loop calls it every tick,
after the safety governor).

Holds, latched until ``reset_faults()`` (the operator's explicit resume,
``POST /api/estop/reset`` then ``POST /api/mode``, as on the CAN drive):

- stale scan or odometry: the newest message older than ``stale_after_s``;
- a dropped rosbridge connection;
- a clock jump: a header stamp that goes backwards, or runs ahead of the
  local clock by more than ``clock_jump_s`` (``drivers.ros.health``).

A hold publishes zero velocity once, then nothing: while it lasts ``send``
publishes no stop and refuses any motion (``RosHold``, a ``MotorFault``), so
the robot's own ``cmd_vel`` timeout keeps it stopped even if that one zero is
lost. A watchdog thread checks between ticks too. Malformed or wrongly typed
messages are dropped and counted (``status().details``); they never reach the
planner, and a topic that only sends those goes stale. Nothing resumes on its
own: a reconnect or fresh data only make a resume possible.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from backend import (
    BackendError,
    BackendInitError,
    DriveState,
    DriveStatus,
    MotorFault,
    RobotBackend,
)
from backend.base import SimulatedWorld
from drivers.ros.config import RosConfig, config_from_settings
from drivers.ros.health import StreamClock
from drivers.ros.messages import (
    MessageError,
    parse_map,
    parse_odom,
    parse_people,
    parse_scan,
    twist_msg,
    twist_type,
)
from drivers.ros.observation import BuilderConfig, NotReady, ObservationBuilder
from drivers.ros.people import PeopleSource, people_source
from planner.state import Command, Observation

log = logging.getLogger(__name__)

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
MAP_TYPE = "nav_msgs/msg/OccupancyGrid"
#: messages kept between two observations (older ones are dropped first)
PENDING = 256


class RosHold(MotorFault):
    """The ROS link is on hold (stale data, lost connection, clock jump) until an explicit resume.

    Attributes:
        reasons: why, oldest first.
    """

    def __init__(self, reasons: tuple[str, ...]) -> None:
        self.reasons = reasons
        super().__init__("; ".join(reasons) or "ros link on hold")


def people_type_name(kind: str) -> str:
    """The ROS 2 type name of a tracks setting: ``people_msgs/People`` -> ``people_msgs/msg/People``."""
    package, name = kind.split("/")
    return f"{package}/msg/{name}"


class RosBackend(RobotBackend):
    """A ROS 2 robot through rosbridge (see the module docstring).

    Args:
        config: topics, frames and timing.
        people: people from the scans when no tracks topic is configured (None: by
            ``config.people``, the lidar tracker by default; nobody when a tracks topic is).
        robot_radius_m, v_max_mps: the robot's body radius and top speed, copied into observations.
        clock: monotonic seconds (the receive clock of the freshness checks).
    """

    name = "ros"

    def __init__(
        self,
        config: RosConfig | None = None,
        people: PeopleSource | None = None,
        robot_radius_m: float = 0.3,
        v_max_mps: float = 1.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.config = cfg = config or RosConfig()
        self._clock = clock
        self._builder = ObservationBuilder(
            BuilderConfig(odom_frame=cfg.odom_frame, base_frame=cfg.base_frame, laser_frame=cfg.laser_frame,
                          map_size_m=cfg.map_size_m, resolution_m=cfg.resolution_m,
                          robot_radius_m=robot_radius_m, v_max_mps=v_max_mps),
            people_source=people if people is not None else people_source("none" if cfg.people_topic else cfg.people),
        )
        self._lock = threading.RLock()
        self._halt = threading.Event()
        self._ros: Any = None
        self._cmd: Any = None
        self._topics: list[Any] = []
        self._watch: threading.Thread | None = None
        self._sender: threading.Thread | None = None
        # twists to publish, in order; the sender thread hands them to roslibpy outside ``_lock``
        # (roslibpy calls our callbacks under its own lock: calling it under ours could deadlock)
        self._outbox: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._clocks = {
            "scan": StreamClock(cfg.scan_topic, cfg.stale_after_s, cfg.clock_jump_s),
            "odom": StreamClock(cfg.odom_topic, cfg.stale_after_s, cfg.clock_jump_s),
        }
        # guarded by _lock
        self._pending: deque[tuple[str, Any]] = deque(maxlen=PENDING)
        self._faults: dict[str, str] = {}  # cause -> reason, oldest first
        self._zero_sent = False
        self._monitoring = False
        self._closing = False
        self._goal: np.ndarray | None = None
        self._published = 0
        self._received: dict[str, int] = {"scan": 0, "odom": 0, "people": 0, "map": 0}
        self._dropped: dict[str, int] = {"scan": 0, "odom": 0, "people": 0, "map": 0}
        self._last_error = ""
        self._connects = 0

    @classmethod
    def from_settings(cls, settings: Any, world: SimulatedWorld | None = None) -> RosBackend:
        """Build from the app's ``PEEKPASS_ROS_*`` settings. Raises: ValueError."""
        return cls(config_from_settings(settings), v_max_mps=float(settings.v_max_mps))

    # -- lifecycle -----------------------------------------------------------------
    def _start(self) -> None:
        """Connect, subscribe, advertise ``/cmd_vel`` and wait for the first scan and odometry.

        Raises: BackendInitError when rosbridge cannot be reached within ``connect_timeout_s``.
        Missing data after the connection is a hold, not an error: the app starts and shows it.
        """
        import roslibpy

        cfg = self.config
        ros = roslibpy.Ros(cfg.host, cfg.port, is_secure=cfg.rosbridge.startswith("wss"), transport="asyncio")
        self._ros = ros
        ros.on("close", self._on_close)
        ros.on("ready", self._on_ready)
        try:
            ros.run(timeout=cfg.connect_timeout_s)
        except Exception as exc:  # noqa: BLE001 - roslibpy raises its own timeout, or OS errors
            stop_reconnecting(ros)
            self._ros = None
            raise BackendInitError(f"cannot reach rosbridge at {cfg.rosbridge}: {exc}") from exc
        subs = [(cfg.scan_topic, SCAN_TYPE, self._on_scan), (cfg.odom_topic, ODOM_TYPE, self._on_odom)]
        if cfg.people_topic:
            subs.append((cfg.people_topic, people_type_name(cfg.people_type), self._on_people))
        if cfg.map_topic:
            subs.append((cfg.map_topic, MAP_TYPE, self._on_map))
        for name, kind, callback in subs:
            topic = roslibpy.Topic(ros, name, kind, throttle_rate=cfg.throttle_ms, queue_length=1)
            topic.subscribe(callback)
            self._topics.append(topic)
        self._cmd = roslibpy.Topic(ros, cfg.cmd_vel_topic, twist_type(cfg.stamped), queue_size=1)
        self._cmd.advertise()
        deadline = time.monotonic() + cfg.connect_timeout_s
        while time.monotonic() < deadline and not all(c.count for c in self._clocks.values()):
            time.sleep(0.01)
        with self._lock:
            self._monitoring = True
            self._check(self._clock())
        self._sender = threading.Thread(target=self._send_loop, name="ros-cmd-vel", daemon=True)
        self._sender.start()
        self._watch = threading.Thread(target=self._watchdog, name="ros-watchdog", daemon=True)
        self._watch.start()

    def _close(self) -> None:
        self._halt.set()
        with self._lock:
            self._closing = True
            connected = self._ros is not None and self._ros.is_connected
        if self._watch is not None:
            self._watch.join(timeout=1.0)
        ros = self._ros
        if ros is None:
            return
        if connected and self._cmd is not None:
            with self._lock:
                self._publish(Command.stop())
        self._outbox.put(None)
        if self._sender is not None:
            self._sender.join(timeout=2.0)
        for topic in self._topics:
            topic.unsubscribe()
        if self._cmd is not None:
            self._cmd.unadvertise()
        try:
            ros.close(timeout=2.0)
        except Exception:  # noqa: BLE001 - closing
            log.debug("rosbridge close timed out")
        stop_reconnecting(ros)
        self._ros = None

    # -- per tick ------------------------------------------------------------------
    def _observe(self) -> Observation:
        with self._lock:
            self._check(self._clock())
            self._drain()
            try:
                return self._builder.build(goal_W=self._goal)
            except NotReady as exc:
                raise BackendError(f"no observation from {self.config.rosbridge}: {exc}") from None

    def _send(self, command: Command) -> None:
        """Publish the twist now; while on hold publish nothing and refuse motion.

        Raises: RosHold while a hold is latched, unless ``command`` is a stop.
        """
        stop = command.v_mps == 0.0 and command.omega_radps == 0.0
        with self._lock:
            self._check(self._clock())
            if self._faults:
                if stop:
                    return
                raise RosHold(tuple(self._faults.values()))
            self._publish(command)

    def _status(self) -> DriveStatus:
        now = self._clock()
        with self._lock:
            self._check(now)
            faults = tuple(self._faults.values())
            connected = self._ros is not None and self._ros.is_connected
            details: dict[str, Any] = {
                "rosbridge": self.config.rosbridge, "distro": self.config.distro, "connected": connected,
                "cmd_vel": f"{self.config.cmd_vel_topic} ({twist_type(self.config.stamped)})",
                "cmd_vel_published": self._published, "received": dict(self._received),
                "dropped": dict(self._dropped), "last_error": self._last_error, "connects": self._connects,
            }
            for key, clk in self._clocks.items():
                age = clk.age_s(now)
                details[f"{key}_age_s"] = round(age, 4) if age != float("inf") else None
        if faults:
            state = DriveState.FAULT
        elif connected and all(c.count for c in self._clocks.values()):
            state = DriveState.READY
        else:
            state = DriveState.IDLE
        return DriveStatus(state=state, faults=faults, details=details)

    def _reset_faults(self) -> None:
        """The explicit resume: allowed once the link is up and scan and odometry are fresh.

        Raises: RosHold naming what still stops it.
        """
        now = self._clock()
        with self._lock:
            blockers = [] if self._ros is not None and self._ros.is_connected else [
                f"rosbridge {self.config.rosbridge} not connected"]
            blockers += [r for r in (c.stale(now) for c in self._clocks.values()) if r]
            if blockers:
                raise RosHold(tuple(f"cannot resume: {b}" for b in blockers))
            self._faults.clear()
            self._zero_sent = False

    def set_goal(self, xy_W: tuple[float, float] | None, tolerance_m: float | None = None) -> None:
        """Set or clear the mission goal, in the odometry frame [m]; the robot does not judge
        arrival (``goal_reached`` stays None), so ``tolerance_m`` is the mission controller's."""
        with self._lock:
            self._goal = None if xy_W is None else np.array(xy_W, dtype=float)

    # -- callbacks (roslibpy's loop thread) ------------------------------------------
    def _receive(self, key: str, parse: Callable[[Any], Any], msg: Any) -> None:
        now = self._clock()
        try:
            value = parse(msg)
        except MessageError as exc:
            with self._lock:
                self._dropped[key] += 1
                self._last_error = f"{key}: {exc}"
            return
        with self._lock:
            self._received[key] += 1
            clk = self._clocks.get(key)
            jump = ""
            if clk is not None:
                jump = clk.check(value.stamp_s, now)
                clk.record(value.stamp_s, now)  # a jump re-bases the clock: fresh data can resume
            if jump:
                self._latch(f"jump:{key}", jump)
                self._pending.clear()
                self._builder.discontinuity()
            self._pending.append((key, value))

    def _on_scan(self, msg: Any) -> None:
        self._receive("scan", lambda m: parse_scan(m, self.config.laser_frame), msg)

    def _on_odom(self, msg: Any) -> None:
        self._receive("odom", lambda m: parse_odom(m, self.config.odom_frame, self.config.base_frame), msg)

    def _on_people(self, msg: Any) -> None:
        self._receive("people", lambda m: parse_people(m, self.config.people_type), msg)

    def _on_map(self, msg: Any) -> None:
        self._receive("map", lambda m: parse_map(m, self.config.odom_frame), msg)

    def _on_close(self, _proto: Any = None) -> None:
        with self._lock:
            if not self._closing:
                self._latch("connection", f"rosbridge connection to {self.config.rosbridge} lost")

    def _on_ready(self, _proto: Any = None) -> None:
        with self._lock:
            self._connects += 1

    # -- internals (lock held) ----------------------------------------------------------
    def _drain(self) -> None:
        while self._pending:
            key, value = self._pending.popleft()
            try:
                if key == "odom":
                    self._builder.add_odom(value)
                elif key == "scan":
                    self._builder.add_scan(value)
                elif key == "people":
                    self._builder.add_people(value)
                else:
                    self._builder.add_map(value)
            except (MessageError, NotReady) as exc:
                self._dropped[key] += 1
                self._last_error = f"{key}: {exc}"

    def _check(self, now: float) -> None:
        if not self._monitoring or self._closing:
            return
        for key, clk in self._clocks.items():
            reason = clk.stale(now)
            if reason:
                self._latch(f"stale:{key}", reason)
        if self._ros is not None and not self._ros.is_connected:
            self._latch("connection", f"rosbridge connection to {self.config.rosbridge} lost")

    def _latch(self, cause: str, reason: str) -> None:
        if cause in self._faults:
            return
        self._faults[cause] = reason
        log.warning("ros link on hold: %s", reason)
        if not self._zero_sent and self._cmd is not None:
            self._zero_sent = True
            self._publish(Command.stop())

    def _publish(self, command: Command) -> None:
        """Queue one twist for the sender thread (lock held); it goes out in this order."""
        cfg = self.config
        stamp = self._clocks["odom"].stamp_now_s(self._clock())
        self._outbox.put(twist_msg(command, cfg.stamped, cfg.base_frame, stamp if math.isfinite(stamp) else 0.0))
        self._published += 1

    def _send_loop(self) -> None:
        while True:
            message = self._outbox.get()
            if message is None:
                return
            self._cmd.publish(message)

    def _watchdog(self) -> None:
        period = 1.0 / self.config.watch_hz
        while not self._halt.wait(period):
            with self._lock:
                self._check(self._clock())


def stop_reconnecting(ros: Any) -> None:
    """Stop roslibpy's automatic reconnects for a connection given up (its factory's stop flag)."""
    factory = ros.factory
    factory._stop = True  # noqa: SLF001 - roslibpy's asyncio factory has no public stop
