"""``RosConfig``: what the ROS 2 backend subscribes, publishes and tolerates.

Built from the app's ``PEEKPASS_ROS_*`` settings by ``config_from_settings``
(read by attribute name, so ``drivers`` never imports ``app``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal
from urllib.parse import urlparse

Distro = Literal["humble", "jazzy"]
PeopleType = Literal["people_msgs/People", "geometry_msgs/PoseArray"]
People = Literal["tracker", "none"]

#: the ROS 2 distributions whose message definitions peekpass speaks
DISTROS: tuple[str, ...] = ("humble", "jazzy")


@dataclass(frozen=True)
class RosConfig:
    """Topics, frames and timing of the ROS 2 link.

    Attributes:
        rosbridge: the robot's rosbridge websocket, ``ws://HOST:PORT``.
        distro: ``humble`` or ``jazzy``; picks the message definitions and whether
            ``/cmd_vel`` is stamped by default (Nav2 on Jazzy expects ``TwistStamped``).
        scan_topic, odom_topic, cmd_vel_topic: the required topics.
        people_topic: person tracks (``people_type``), None: none subscribed.
        people_type: ``people_msgs/People`` (ids, positions, velocities) or a
            ``geometry_msgs/PoseArray`` of people (positions only: ids and velocities
            come from nearest-neighbour association across messages).
        people: without a ``people_topic``, the people of the observation: ``"tracker"``
            (the lidar tracker on the scans, ``drivers.ros.people``) or ``"none"`` (nobody).
        map_topic: a ``nav_msgs/OccupancyGrid`` in the odometry frame, None: the map is
            accumulated from the scans.
        cmd_vel_stamped: publish ``TwistStamped`` (True) or ``Twist`` (False); None: by distro.
        odom_frame, base_frame, laser_frame: the frame names messages must carry.
        stale_after_s: scan or odometry older than this puts the robot on hold [s].
        clock_jump_s: a stamp that runs ahead of the receive clock by more than this
            (or goes backwards at all) puts the robot on hold [s].
        connect_timeout_s: longest wait for the connection and the first messages [s].
        throttle_ms: rosbridge ``throttle_rate`` of the subscriptions [ms] (0: every message).
        watch_hz: rate of the watchdog that holds the robot between ticks [Hz].
        map_size_m: side of the square map window accumulated around the robot [m].
        resolution_m: its cell size [m].
    """

    rosbridge: str = "ws://127.0.0.1:9090"
    distro: Distro = "humble"
    scan_topic: str = "/scan"
    odom_topic: str = "/odom"
    cmd_vel_topic: str = "/cmd_vel"
    people_topic: str | None = None
    people_type: PeopleType = "people_msgs/People"
    people: People = "tracker"
    map_topic: str | None = None
    cmd_vel_stamped: bool | None = None
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    laser_frame: str = "laser"
    stale_after_s: float = 0.5
    clock_jump_s: float = 1.0
    connect_timeout_s: float = 5.0
    throttle_ms: int = 0
    watch_hz: float = 50.0
    map_size_m: float = 30.0
    resolution_m: float = 0.1

    def __post_init__(self) -> None:
        if self.distro not in DISTROS:
            raise ValueError(f"unknown ROS 2 distribution {self.distro!r}; valid: {', '.join(DISTROS)}")
        if self.people not in ("tracker", "none"):
            raise ValueError(f"unknown people source {self.people!r}; valid: tracker, none")
        url = urlparse(self.rosbridge)
        if url.scheme not in ("ws", "wss") or not url.hostname:
            raise ValueError(f"rosbridge must be ws://HOST:PORT, got {self.rosbridge!r}")
        for value, what in ((self.stale_after_s, "stale_after_s"), (self.clock_jump_s, "clock_jump_s"),
                            (self.connect_timeout_s, "connect_timeout_s"), (self.watch_hz, "watch_hz"),
                            (self.map_size_m, "map_size_m"), (self.resolution_m, "resolution_m")):
            if not value > 0.0:
                raise ValueError(f"{what} must be > 0, got {value}")

    @property
    def host(self) -> str:
        """The rosbridge host name."""
        return str(urlparse(self.rosbridge).hostname)

    @property
    def port(self) -> int:
        """The rosbridge port (9090 when the URL names none)."""
        return urlparse(self.rosbridge).port or 9090

    @property
    def stamped(self) -> bool:
        """Whether ``/cmd_vel`` carries ``TwistStamped``."""
        return self.distro == "jazzy" if self.cmd_vel_stamped is None else self.cmd_vel_stamped


def config_from_settings(settings: Any) -> RosConfig:
    """The ``RosConfig`` of the app's settings (``ros_*`` attributes).

    Raises: ValueError for inconsistent settings (e.g. a URL that is not ``ws://``).
    """
    return RosConfig(
        rosbridge=settings.ros_rosbridge,
        distro=settings.ros_distro,
        scan_topic=settings.ros_scan_topic,
        odom_topic=settings.ros_odom_topic,
        cmd_vel_topic=settings.ros_cmd_vel_topic,
        people_topic=settings.ros_people_topic or None,
        people_type=settings.ros_people_type,
        people=settings.ros_people,
        map_topic=settings.ros_map_topic or None,
        cmd_vel_stamped=settings.ros_cmd_vel_stamped,
        odom_frame=settings.ros_odom_frame,
        base_frame=settings.ros_base_frame,
        laser_frame=settings.ros_laser_frame,
        stale_after_s=settings.ros_stale_after_s,
        clock_jump_s=settings.ros_clock_jump_s,
        connect_timeout_s=settings.ros_connect_timeout_s,
        throttle_ms=settings.ros_throttle_ms,
    )
