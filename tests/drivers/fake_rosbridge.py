"""A rosbridge v2 server for the tests, on 127.0.0.1, and a simulated robot behind it.

``FakeRosbridge`` speaks the rosbridge v2 JSON protocol over a websocket
(``websockets``' asyncio server in its own thread): the client operations
``advertise``, ``unadvertise``, ``publish``, ``subscribe`` (with
``throttle_rate``), ``unsubscribe`` and ``call_service`` (``/rosapi/topics``
only), and ``status`` messages back for what it refuses: malformed JSON, an
unknown operation, a subscription or advertisement whose type disagrees with
the topic's, a publish on a topic nobody advertised. Faults are injected from
the test: ``drop()`` aborts every connection (no close handshake),
``refuse`` turns new connections away, ``delay_s`` holds back every message
to the clients, ``send_raw`` sends any text.

``FakeRobot`` is the robot: a differential-drive base in a straight hallway
(walls at ``y = +-width/2`` of its odometry frame) that drives by the latest
``/cmd_vel`` it got (``Twist`` or ``TwistStamped``) and publishes
``nav_msgs/Odometry`` and ``sensor_msgs/LaserScan`` (its scans see the walls
and any ``Walker`` bodies walking the hallway), with per-topic faults:
pause a topic, offset its stamps (a clock jump), make its messages malformed
or of the wrong type.
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed


@dataclass
class _Subscription:
    sub_id: str
    topic: str
    msg_type: str
    throttle_s: float
    last_sent: float = -math.inf


@dataclass(eq=False)
class _Client:
    ws: ServerConnection
    subs: dict[str, _Subscription] = field(default_factory=dict)
    advertised: set[str] = field(default_factory=set)


def _norm(msg_type: str) -> str:
    """``pkg/msg/Name`` and ``pkg/Name`` name the same type (rosbridge accepts both on ROS 2)."""
    parts = msg_type.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 and parts[1] == "msg" else msg_type


class FakeRosbridge:
    """The rosbridge v2 server (module docstring). Use as a context manager.

    Attributes:
        received: topic -> ``[(monotonic receive time, msg)]`` of client publishes.
        ops: every operation a client sent, in order (``op`` and ``topic``).
        statuses: every ``status`` message sent back.
        delay_s: added delay of every server-to-client message [s].
        refuse: turn new connections away (closed at once).
    """

    def __init__(self) -> None:
        self.topics: dict[str, str] = {}
        self.received: dict[str, list[tuple[float, dict[str, Any]]]] = {}
        self.ops: list[tuple[str, str]] = []
        self.statuses: list[dict[str, Any]] = []
        self.delay_s = 0.0
        self.refuse = False
        self.connections = 0
        self.on_publish: list[Any] = []
        self._clients: set[_Client] = set()
        self._lock = threading.Lock()
        self._loop = asyncio.new_event_loop()
        self._server: Server | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, name="fake-rosbridge", daemon=True)
        self.port = 0

    # -- lifecycle -----------------------------------------------------------------
    def start(self) -> FakeRosbridge:
        self._thread.start()
        future = asyncio.run_coroutine_threadsafe(self._serve(), self._loop)
        self.port = future.result(timeout=5.0)
        return self

    async def _serve(self) -> int:
        self._server = await serve(self._handler, "127.0.0.1", 0)
        return int(self._server.sockets[0].getsockname()[1])

    def stop(self) -> None:
        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
                await self._server.wait_closed()
            pending = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in pending:
                task.cancel()
            await asyncio.gather(*pending, return_exceptions=True)

        if self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(shutdown(), self._loop).result(timeout=5.0)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)

    def __enter__(self) -> FakeRosbridge:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    # -- test side (any thread) -----------------------------------------------------------
    def advertise(self, topic: str, msg_type: str) -> None:
        """A publisher on the robot side (what ``/rosapi/topics`` lists)."""
        with self._lock:
            self.topics[topic] = msg_type

    def publish(self, topic: str, msg: dict[str, Any]) -> None:
        """Publish from the robot side to every subscriber of ``topic``, whatever ``msg`` holds
        (a wrongly typed publisher on a topic is what ``FakeRobot.wrong_type`` injects)."""
        asyncio.run_coroutine_threadsafe(self._fan_out(topic, msg), self._loop)

    def send_raw(self, text: str) -> None:
        """Send ``text`` as one frame to every client."""
        async def go() -> None:
            for client in list(self._clients):
                await self._send_text(client, text)

        asyncio.run_coroutine_threadsafe(go(), self._loop)

    def drop(self) -> None:
        """Abort every connection, without a close handshake (a cable pulled)."""
        def abort() -> None:
            for client in list(self._clients):
                client.ws.transport.abort()

        self._loop.call_soon_threadsafe(abort)

    def subscribers(self, topic: str) -> int:
        with self._lock:
            return sum(1 for c in self._clients for s in c.subs.values() if s.topic == topic)

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self.received.get(topic, []))

    # -- the server (its loop thread) ---------------------------------------------------
    async def _handler(self, ws: ServerConnection) -> None:
        if self.refuse:
            await ws.close(1013, "refused by the test")
            return
        client = _Client(ws)
        with self._lock:
            self._clients.add(client)
            self.connections += 1
        try:
            async for text in ws:
                await self._handle(client, text if isinstance(text, str) else text.decode())
        except ConnectionClosed:
            pass
        finally:
            with self._lock:
                self._clients.discard(client)

    async def _status(self, client: _Client, level: str, text: str, op_id: str = "") -> None:
        status = {"op": "status", "level": level, "msg": text}
        if op_id:
            status["id"] = op_id
        self.statuses.append(status)
        await self._send_text(client, json.dumps(status))

    async def _send_text(self, client: _Client, text: str) -> None:
        try:
            await client.ws.send(text)
        except ConnectionClosed:
            pass

    async def _handle(self, client: _Client, text: str) -> None:
        try:
            message = json.loads(text)
            op = message["op"]
        except (json.JSONDecodeError, KeyError, TypeError):
            await self._status(client, "error", f"malformed message: {text[:80]!r}")
            return
        topic = str(message.get("topic", message.get("service", "")))
        op_id = str(message.get("id", ""))
        with self._lock:
            self.ops.append((op, topic))
        if op == "advertise":
            kind = str(message.get("type", ""))
            with self._lock:
                known = self.topics.get(topic)
                if known is None or _norm(known) == _norm(kind):
                    self.topics[topic] = kind
                    client.advertised.add(topic)
                    known = None
            if known is not None:
                await self._status(client, "error", f"topic {topic} already has type {known}, not {kind}", op_id)
        elif op == "unadvertise":
            client.advertised.discard(topic)
        elif op == "publish":
            if topic not in client.advertised:
                await self._status(client, "error", f"publish on {topic} without advertise", op_id)
                return
            msg = message.get("msg", {})
            with self._lock:
                self.received.setdefault(topic, []).append((time.monotonic(), msg))
            for callback in list(self.on_publish):
                callback(topic, msg)
            await self._fan_out(topic, msg, sender=client)
        elif op == "subscribe":
            kind = str(message.get("type", ""))
            with self._lock:
                known = self.topics.get(topic)
            if known is not None and kind and _norm(known) != _norm(kind):
                await self._status(client, "error", f"cannot subscribe {topic}: type {kind} does not match {known}",
                                   op_id)
                return
            throttle = float(message.get("throttle_rate", 0) or 0) / 1000.0
            with self._lock:
                client.subs[op_id or topic] = _Subscription(op_id or topic, topic, kind, throttle)
        elif op == "unsubscribe":
            with self._lock:
                for key in [k for k, s in client.subs.items() if s.topic == topic and (not op_id or k == op_id)]:
                    del client.subs[key]
        elif op == "call_service":
            await self._service(client, message)
        else:
            await self._status(client, "error", f"unknown operation {op!r}", op_id)

    async def _service(self, client: _Client, message: dict[str, Any]) -> None:
        service = message.get("service")
        reply: dict[str, Any] = {"op": "service_response", "service": service, "id": message.get("id")}
        if service == "/rosapi/topics":
            with self._lock:
                names = sorted(self.topics)
                reply |= {"values": {"topics": names, "types": [self.topics[n] for n in names]}, "result": True}
        else:
            reply |= {"values": f"service {service} does not exist", "result": False}
        await self._send_text(client, json.dumps(reply))

    async def _fan_out(self, topic: str, msg: dict[str, Any], sender: _Client | None = None) -> None:
        if self.delay_s > 0:
            await asyncio.sleep(self.delay_s)
        text = json.dumps({"op": "publish", "topic": topic, "msg": msg})
        now = time.monotonic()
        with self._lock:
            targets = []
            for client in self._clients:
                for sub in client.subs.values():
                    if sub.topic == topic and client is not sender and now - sub.last_sent >= sub.throttle_s:
                        sub.last_sent = now
                        targets.append(client)
        for client in targets:
            await self._send_text(client, text)


def stamp(t_s: float) -> dict[str, int]:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def quaternion(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


#: body radius of a walker in the scans [m]
BODY_RADIUS_M = 0.25


def scan_ranges(x: float, y: float, yaw: float, width_m: float, beams: int, bodies: list[tuple[float, float]],
                range_max_m: float = 10.0) -> np.ndarray:
    """``(beams,)`` ranges [m] over 360 degrees from ``-pi`` (robot frame) of a laser at ``(x, y, yaw)`` in a
    straight hallway (walls at ``y = +-width_m/2``) with round bodies of ``BODY_RADIUS_M`` at ``bodies``;
    ``inf`` where a beam returns nothing within ``range_max_m``."""
    a = yaw - math.pi + np.arange(beams) * (2 * math.pi / beams)
    dx, dy = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(dy > 1e-9, (width_m / 2 - y) / dy, np.where(dy < -1e-9, (-width_m / 2 - y) / dy, np.inf))
        for bx, by in bodies:
            along = (bx - x) * dx + (by - y) * dy
            disc = along**2 - ((bx - x) ** 2 + (by - y) ** 2 - BODY_RADIUS_M**2)
            near = along - np.sqrt(np.maximum(disc, 0.0))
            r = np.where((disc >= 0.0) & (near > 0.0), np.minimum(r, near), r)
    return np.where(r < range_max_m, r, np.inf)


@dataclass(frozen=True)
class Walker:
    """A body walking the fake robot's hallway at constant velocity, from ``start_xy`` when the robot starts.

    Attributes:
        start_xy: ``(x, y)`` in the odometry frame [m]; ``velocity``: ``(vx, vy)`` [m/s].
    """

    start_xy: tuple[float, float]
    velocity: tuple[float, float]

    def at(self, t_s: float) -> tuple[float, float]:
        return (self.start_xy[0] + self.velocity[0] * t_s, self.start_xy[1] + self.velocity[1] * t_s)


class FakeRobot:
    """A simulated base behind a ``FakeRosbridge`` (module docstring). Use as a context manager.

    Args:
        bridge: the server it publishes through.
        width_m: hallway width [m]; ``beams``: laser beams over 360 degrees.
        scan_hz, odom_hz: publishing rates [Hz].
        walkers: bodies in the hallway the scans see.
    """

    def __init__(self, bridge: FakeRosbridge, width_m: float = 3.0, beams: int = 180,
                 scan_hz: float = 20.0, odom_hz: float = 40.0, start_xy: tuple[float, float] = (0.0, 0.0),
                 walkers: tuple[Walker, ...] = ()) -> None:
        self.bridge = bridge
        self.walkers = walkers
        self.started = time.monotonic()
        self.width_m = width_m
        self.beams = beams
        self.scan_hz, self.odom_hz = scan_hz, odom_hz
        self.x, self.y = start_xy
        self.yaw = self.v = self.omega = 0.0
        self.paused: set[str] = set()
        self.stamp_offset_s: dict[str, float] = {}
        self.malformed: set[str] = set()
        self.wrong_type: set[str] = set()
        self.twists: list[tuple[float, float]] = []
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-robot", daemon=True)
        bridge.advertise("/scan", "sensor_msgs/msg/LaserScan")
        bridge.advertise("/odom", "nav_msgs/msg/Odometry")
        bridge.on_publish.append(self._on_publish)

    def __enter__(self) -> FakeRobot:
        self.started = time.monotonic()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._halt.set()
        self._thread.join(timeout=2.0)

    def _on_publish(self, topic: str, msg: dict[str, Any]) -> None:
        if topic != "/cmd_vel":
            return
        twist = msg.get("twist", msg)
        self.v, self.omega = float(twist["linear"]["x"]), float(twist["angular"]["z"])
        self.twists.append((self.v, self.omega))

    def _stamp(self, topic: str) -> dict[str, int]:
        return stamp(time.time() + self.stamp_offset_s.get(topic, 0.0))

    def odom_msg(self) -> dict[str, Any]:
        return {
            "header": {"stamp": self._stamp("/odom"), "frame_id": "odom"}, "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": self.x, "y": self.y, "z": 0.0}, "orientation": quaternion(self.yaw)},
                     "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": {"x": self.v, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": self.omega}}, "covariance": [0.0] * 36},
        }

    def scan_msg(self) -> dict[str, Any]:
        inc = 2 * math.pi / self.beams
        bodies = [w.at(time.monotonic() - self.started) for w in self.walkers]
        ranges = [float(r) if math.isfinite(r) else None  # rosbridge writes inf as null
                  for r in scan_ranges(self.x, self.y, self.yaw, self.width_m, self.beams, bodies)]
        return {
            "header": {"stamp": self._stamp("/scan"), "frame_id": "laser"},
            "angle_min": -math.pi, "angle_max": math.pi - inc, "angle_increment": inc,
            "time_increment": 0.0, "scan_time": 1.0 / self.scan_hz, "range_min": 0.05, "range_max": 10.0,
            "ranges": ranges, "intensities": [],
        }

    def _emit(self, topic: str, msg: dict[str, Any]) -> None:
        if topic in self.paused:
            return
        if topic in self.malformed:
            msg = {"header": msg["header"], "ranges": "garbage", "pose": None}
        if topic in self.wrong_type:
            msg = {"data": "a std_msgs/String on " + topic}
        self.bridge.publish(topic, msg)

    def _run(self) -> None:
        dt = 1.0 / self.odom_hz
        every = max(1, int(round(self.odom_hz / self.scan_hz)))
        k = 0
        next_t = time.monotonic()
        while not self._halt.is_set():
            self.yaw += self.omega * dt
            self.x += self.v * math.cos(self.yaw) * dt
            self.y += self.v * math.sin(self.yaw) * dt
            self._emit("/odom", self.odom_msg())
            if k % every == 0:
                self._emit("/scan", self.scan_msg())
            k += 1
            next_t += dt
            self._halt.wait(max(0.0, next_t - time.monotonic()))
