"""``peekpass ros-check --rosbridge ws://HOST:9090``: is the robot's ROS 2 link usable?

Connects to rosbridge (``roslibpy``), asks ``/rosapi/topics`` for every
topic and its type, subscribes to each for ``--duration`` seconds, prints
each topic's type, message count and rate, and exits: 0 when the scan and
odometry topics the ``ros`` backend needs are there and delivering, 1 when
not (the line says which), 2 when rosbridge cannot be reached.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from drivers.ros.config import RosConfig
from experiments.errors import UsageError


@dataclass
class TopicRate:
    """Messages seen on one topic during the check."""

    topic: str
    msg_type: str
    count: int = 0
    first_s: float = 0.0
    last_s: float = 0.0

    @property
    def rate_hz(self) -> float:
        """Messages per second between the first and the last one (0 with fewer than two)."""
        return (self.count - 1) / (self.last_s - self.first_s) if self.count > 1 and self.last_s > self.first_s else 0.0


@dataclass
class CheckReport:
    """What ``ros-check`` found."""

    rosbridge: str
    connected: bool = False
    error: str = ""
    topics: list[TopicRate] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"rosbridge": self.rosbridge, "connected": self.connected, "error": self.error,
                "missing": self.missing,
                "topics": [{"topic": t.topic, "type": t.msg_type, "messages": t.count,
                            "rate_hz": round(t.rate_hz, 2)} for t in self.topics]}


def check_link(url: str, duration_s: float = 2.0, timeout_s: float = 5.0,
               required: tuple[str, ...] = ("/scan", "/odom")) -> CheckReport:
    """Connect, list and count (module docstring). Raises: ValueError for a URL that is not ws://."""
    import roslibpy

    # optional dependency: drivers.ros.backend needs roslibpy, imported just above
    from drivers.ros.backend import stop_reconnecting

    config = RosConfig(rosbridge=url)
    report = CheckReport(rosbridge=url)
    ros = roslibpy.Ros(config.host, config.port, is_secure=url.startswith("wss"), transport="asyncio")
    try:
        ros.run(timeout=timeout_s)
    except Exception as exc:  # noqa: BLE001 - roslibpy's timeout, or OS errors
        stop_reconnecting(ros)
        report.error = f"cannot reach rosbridge at {url}: {exc}"
        return report
    report.connected = True
    try:
        service = roslibpy.Service(ros, "/rosapi/topics", "rosapi/Topics")
        try:
            result = service.call(roslibpy.ServiceRequest(), timeout=timeout_s)
        except Exception as exc:  # noqa: BLE001 - a missing rosapi node times out or fails
            report.error = f"/rosapi/topics failed (is rosapi running beside rosbridge?): {exc}"
            return report
        lock = threading.Lock()
        rates = [TopicRate(t, k) for t, k in zip(result["topics"], result["types"], strict=False)]
        subs = []
        for rate in rates:
            def seen(_msg: Any, rate: TopicRate = rate) -> None:
                now = time.monotonic()
                with lock:
                    if not rate.count:
                        rate.first_s = now
                    rate.count += 1
                    rate.last_s = now

            topic = roslibpy.Topic(ros, rate.topic, rate.msg_type)
            topic.subscribe(seen)
            subs.append(topic)
        time.sleep(duration_s)
        for topic in subs:
            topic.unsubscribe()
        with lock:
            report.topics = sorted(rates, key=lambda r: r.topic)
        counts = {r.topic: r.count for r in report.topics}
        report.missing = [t for t in required if not counts.get(t)]
    finally:
        try:
            ros.close(timeout=2.0)
        except Exception:  # noqa: BLE001 - closing
            pass
        stop_reconnecting(ros)
    return report


def cli_check(args: argparse.Namespace) -> int:
    """``peekpass ros-check``: print the topics with rates; exit 0 (usable), 1 (data missing), 2 (no link)."""

    try:
        report = check_link(args.rosbridge, duration_s=args.duration, timeout_s=args.timeout,
                            required=(args.scan_topic, args.odom_topic))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(report.as_dict(), sort_keys=True))
    elif report.connected:
        print(f"rosbridge {report.rosbridge}: connected; {len(report.topics)} topics over {args.duration:g} s")
        for t in report.topics:
            print(f"  {t.topic:32s} {t.msg_type:36s} {t.count:6d} msgs  {t.rate_hz:7.2f} Hz")
    if report.error:
        print(f"peekpass ros-check: {report.error}", file=sys.stderr)
        return 2 if not report.connected else 1
    if report.missing:
        print(f"peekpass ros-check: no messages on {', '.join(report.missing)}: the ros backend would hold",
              file=sys.stderr)
        return 1
    return 0
