"""Application settings: one pydantic ``BaseSettings`` read from ``PEEKPASS_*`` variables.

The dashboard app serves the risk-aware peek-and-pass planner of Sharma & How,
"Look Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation
in Crowded Hallways". Settings are built inside ``create_app()`` (never at
import); ``peekpass serve`` flags override the environment.

The safety limits here are upper bounds set by whoever deploys the robot. No
REST or GUI parameter can loosen them: the governor reads them once at start.
Every number has physical bounds (a limit of 1e9 would switch the clamp or the
ramp off), every value is checked when the settings are built, and a
``PEEKPASS_*`` variable that names no setting is reported with the closest
valid name (``unknown_variables``). docs/DASHBOARD.md lists the bounds.
"""

from __future__ import annotations

import difflib
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, TextIO

from pydantic import Field, SecretStr, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from experiments.names import PlannerName, PredictorName, RearModelName, ScenarioName

log = logging.getLogger(__name__)

#: prefix of every setting's environment variable
ENV_PREFIX = "PEEKPASS_"


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/peekpass``, or ``~/.local/share/peekpass``."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "peekpass"


class Settings(BaseSettings):
    """Everything the server needs, with ``PEEKPASS_`` environment names.

    Attributes are grouped: server, runtime, safety governor, viser, CAN drive.
    Numbers are finite and bounded; names (scenario, planner, CAN interface)
    must be ones the program knows.

    Raises:
        pydantic.ValidationError: a value out of bounds or unknown (the error's
            location is the field name; ``describe_error`` makes one line of it).
    """

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, extra="ignore", frozen=True, allow_inf_nan=False
    )

    # -- server -------------------------------------------------------------
    host: str = "127.0.0.1"
    """Bind address of the HTTP server."""
    port: int = Field(default=8000, ge=0, le=65535)
    """HTTP port (0 picks a free one)."""
    http_max_connections: int = Field(default=256, ge=8, le=4096)
    """Open HTTP/WebSocket connections at most (lowered to stay below the fd limit)."""
    http_header_timeout_s: float = Field(default=5.0, ge=0.2, le=60.0)
    """A whole request (head and body) must arrive within this [s] (see app.web.http_guard)."""
    http_rate_per_s: float = Field(default=100.0, ge=1.0, le=100_000.0)
    """HTTP requests per second served to each client address; more wait their turn (app.web.pacing)."""
    http_burst: int = Field(default=100, ge=1, le=100_000)
    """HTTP requests a client address may send at once before pacing starts (app.web.pacing)."""
    estop_listener: bool = True
    """Serve the reserved e-stop listener (app.web.estop_listener) beside the HTTP server."""
    estop_host: str = "127.0.0.1"
    """Bind address of the e-stop listener (non-loopback needs a token)."""
    estop_port: int = Field(default=8001, ge=0, le=65535)
    """Port of the e-stop listener (0 picks a free one)."""

    # -- access and records (see app.web.security, app.runtime.store) ---------------------
    token: SecretStr | None = None
    """Access token (``PEEKPASS_TOKEN``); required to bind anything but loopback."""
    allowed_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Extra browser origins (``scheme://host:port``) allowed besides the server's own.

    From the environment: a JSON list, e.g. ``["https://console.lab:9000"]``.
    """
    docs: bool | None = None
    """Serve /docs and the OpenAPI schema (None: only when bound to loopback)."""
    data_dir: Path = Field(default_factory=default_data_dir)
    """Where the run history database lives (``PEEKPASS_DATA_DIR``)."""
    store: bool = True
    """Record missions and run results in ``data_dir`` (tests may switch it off)."""
    record: bool = True
    """Record each mission to MCAP under ``data_dir/recordings`` (``app.web.recordings``)."""
    recordings_max_mb: float = Field(default=2000.0, ge=1.0, le=10_000_000.0)
    """Size cap of ``data_dir/recordings`` [MB]; past it the oldest recordings are deleted first."""
    replay_max_chunk_mb: float = Field(default=64.0, ge=1.0, le=4096.0)
    """Most one MCAP chunk may decompress to when a recording is read (replay, history) [MB];
    a chunk that declares or inflates to more is refused (``recording.reader.ReadLimits``)."""
    replay_max_file_mb: float = Field(default=2000.0, ge=1.0, le=1_000_000.0)
    """Most one recording may decompress to in all when it is read [MB]; past it, refused."""
    foxglove_port: int | None = Field(default=None, ge=0, le=65535)
    """Publish the recorded channels live to Foxglove on 127.0.0.1 at this port (None: off;
    refused with a token: the SDK's WebSocket server cannot check one)."""

    tuning_workers: int = Field(default=1, ge=1, le=64)
    """Local worker processes of a tuning job (``app.web.tuning``)."""
    tuning_nice: int = Field(default=10, ge=0, le=19)
    """Niceness of local tuning workers: they run at low priority beside the control loop."""
    tuning_cluster: str | None = Field(default=None, max_length=200)
    """Dask scheduler address for tuning jobs (as ``peekpass sweep --cluster``); None: local workers."""

    # -- runtime ------------------------------------------------------------
    backend: Literal["sim", "can", "ros"] = "sim"
    """Robot backend name (see ``backend.BACKENDS``)."""
    scenario: ScenarioName = "hallway-50"
    """Simulator scenario at start (one of ``sim.scenarios.SCENARIOS``)."""
    seed: int = Field(default=0, ge=0, le=2**32 - 1)
    """Simulator seed at start."""
    crowd_model: Literal["social-force", "jupedsim"] = "social-force"
    """Who moves the simulator's people: the built-in social force or JuPedSim (docs/SOCNAV.md)."""
    planner: PlannerName = "peek"
    """Planner at start (a name of ``planner.registry.PLANNERS``); falls back to the first available one."""
    predictor: PredictorName | None = None
    """Human predictor of every peek-family planner the app builds (``cv``, ``sgan``, ``resmix``);
    None keeps the planner's default (cv). Changed live through ``PATCH /api/params``."""
    rear_model: RearModelName | None = None
    """Rear model of every peek-family planner's prediction (``none``, ``yield``;
    ``planner.prediction.rear_yield``); None keeps the planner's default (none).
    Changed live through ``PATCH /api/params``."""
    demo: bool = True
    """Start a demo mission to the far end of the hallway that restarts when done."""
    mission_queue_max: int = Field(default=100, ge=1, le=10_000)
    """Most queued or active missions; ``POST /api/missions`` past it is a 409."""
    tick_hz: float = Field(default=10.0, ge=1.0, le=100.0)
    """Control-loop rate [Hz]; the simulator advances in real time. 20 Hz (a 50 ms period,
    25 ms of planner budget) is issue 20's target rate, not yet the default: on the 2-core
    machine its targets were missed and, under load, it faults on planner deadlines
    (docs/BENCHMARKS.md, "20 Hz server loop"). Headless episodes keep their own 0.1 s step."""
    realtime: bool = True
    """Sleep to hold the tick rate (False: run ticks back to back, for tests)."""
    planner_process: bool = True
    """Run the planner in its own process so planning never holds the web server's GIL."""
    planner_timeout_s: float = Field(default=2.0, ge=0.05, le=30.0)
    """A planner process that does not answer a tick within this is restarted [s]."""
    degrade: bool = True
    """While ticks run late (a smoothed tick time over 70 % of the period), plan with a smaller
    soft search: ``psi_samples`` and ``prediction_samples`` halved per level, up to an eighth, and
    from level 2 fewer candidates (``branch_turn_levels`` at most 3), back up once ticks fit again;
    the fail-safe's test still runs on every candidate and the state says so (``degraded``;
    ``app.runtime.soft_search``). False: always plan as set."""
    stream_candidates: int = Field(default=12, ge=0, le=200)
    """Top-N candidate trajectories sent per stream frame."""
    stream_samples: int = Field(default=6, ge=0, le=100)
    """Predicted samples per human sent per stream frame (decimated)."""
    stream_psi: int = Field(default=40, ge=0, le=1000)
    """Hypothetical-human (Psi) rollouts sent per stream frame (decimated)."""
    stream_front: int = Field(default=300, ge=0, le=5000)
    """Points of the fail-safe's reachable front sent per stream frame (decimated)."""
    stream_time_stride: int = Field(default=2, ge=1, le=10)
    """Send every n-th time step of predicted and Psi rollouts."""
    grid_period_s: float = Field(default=1.0, ge=0.1, le=60.0)
    """The costmap/visibility image is resent at least this often [s]."""

    # -- safety governor ----------------------------------------------------
    v_max_mps: float = Field(default=3.0, gt=0.0, le=10.0)
    """Absolute speed limit [m/s] (the robot profile may be lower)."""
    omega_max_radps: float = Field(default=2.5, gt=0.0, le=10.0)
    """Absolute turn-rate limit [rad/s]."""
    accel_max_mps2: float = Field(default=3.0, gt=0.0, le=10.0)
    """Linear acceleration limit [m/s^2] (braking to a stop is always allowed at this rate); at most ~1 g."""
    ang_accel_max_radps2: float = Field(default=6.0, gt=0.0, le=30.0)
    """Angular acceleration limit [rad/s^2]."""
    command_timeout_s: float = Field(default=0.5, ge=0.01, le=5.0)
    """No fresh planner command for this long -> zero velocity [s]."""
    teleop_timeout_s: float = Field(default=0.5, ge=0.01, le=5.0)
    """A teleop command is valid for this long (hold-to-drive) [s]."""
    separation_gain_per_s: float = Field(default=1.5, ge=0.1, le=5.0)
    """k in v <= k * (d - d_min): speed allowed per metre of clearance [1/s].

    At most 5/s: 3 m/s then needs 0.6 m of clearance, already less than the
    1.5 m a 3 m/s^2 brake needs, so a larger k would no longer be a clamp.
    """
    separation_min_m: float = Field(default=0.15, ge=0.0, le=2.0)
    """d_min: surface-to-surface clearance at which the robot must be stopped [m]."""
    teleop_v_max_mps: float = Field(default=1.5, gt=0.0, le=10.0)
    """Teleop speed limit [m/s]."""
    failsafe: bool = True
    """The governor's fail-safe (``safety.law``): every command, planner and teleop alike, must
    keep a way to stop ahead of anyone hidden in unseen space (the planner's test,
    ``planner.failsafe.check_motion``); on a hold it runs the stored contingency.

    On for ``serve`` on either backend and for headless episodes (``peekpass run``, sweeps,
    tune, golden) unless they run ``--raw``.
    """
    hidden_speed_bound_mps: float = Field(default=1.5, gt=0.0, le=10.0)
    """Deploy-time floor of the top speed of a person hidden in unseen space [m/s]
    (``PEEKPASS_HIDDEN_SPEED_BOUND_MPS``): the governor tests against the larger of it and the
    planner's ``hidden_speed_bound_mps``, so the dashboard may raise the bound, never lower it."""

    # -- viser 3D view ------------------------------------------------------
    viser: bool = True
    """Start the viser 3D view (tests switch it off)."""
    viser_host: str = "127.0.0.1"
    """Bind address of the viser server (loopback only, see app.web.security)."""
    viser_port: int = Field(default=8080, ge=0, le=65535)
    """Port of the viser server."""

    # -- CAN drive (ODrive CAN Simple) ----------------------------------------
    can_interface: str = "virtual"
    """python-can interface name (socketcan, virtual, ...; one of ``can.VALID_INTERFACES``)."""
    can_channel: str = "peekpass"
    """python-can channel (e.g. can0)."""
    can_bitrate: int = Field(default=500_000, ge=10_000, le=1_000_000)
    """CAN bitrate [bit/s]: classic CAN, 10 kbit/s to 1 Mbit/s; must match the ODrive."""
    odrive_left_node: int = Field(default=0, ge=0, le=63)
    """CAN node id of the left wheel's axis."""
    odrive_right_node: int = Field(default=1, ge=0, le=63)
    """CAN node id of the right wheel's axis."""
    wheel_radius_m: float = Field(default=0.08, ge=0.01, le=1.0)
    """Wheel radius [m]."""
    track_width_m: float = Field(default=0.45, ge=0.05, le=3.0)
    """Distance between the wheels' contact points [m]."""
    gear_ratio: float = Field(default=1.0, ge=0.1, le=200.0)
    """Motor turns per wheel turn."""
    left_sign: int = 1
    """+1 if a positive motor velocity drives the left wheel forward, else -1."""
    right_sign: int = -1
    """+1 if a positive motor velocity drives the right wheel forward, else -1."""
    fake_odrive: bool = False
    """Run fake ODrive nodes in-process on the virtual bus (no hardware)."""

    # -- ROS 2 robot over rosbridge (drivers.ros; docs/HARDWARE.md) -------------
    ros_rosbridge: str = Field(default="ws://127.0.0.1:9090", pattern=r"^wss?://[^/\s]+", max_length=200)
    """The robot's rosbridge websocket (``rosbridge_server``), ``ws://HOST:PORT``."""
    ros_distro: Literal["humble", "jazzy"] = "humble"
    """ROS 2 distribution of the robot (message definitions; Jazzy stamps ``/cmd_vel`` by default)."""
    ros_scan_topic: str = "/scan"
    """``sensor_msgs/LaserScan`` topic."""
    ros_odom_topic: str = "/odom"
    """``nav_msgs/Odometry`` topic."""
    ros_cmd_vel_topic: str = "/cmd_vel"
    """Velocity command topic (published once per control tick)."""
    ros_cmd_vel_stamped: bool | None = None
    """Publish ``TwistStamped`` (true) or ``Twist`` (false) on the command topic; unset: by distribution."""
    ros_people_topic: str | None = None
    """Person tracks topic (e.g. ``/people``); unset: none (people from the lidar, ``ros_people``)."""
    ros_people: Literal["tracker", "none"] = "tracker"
    """Without a person tracks topic: people from the lidar tracker (``tracker``) or nobody (``none``)."""
    ros_people_type: Literal["people_msgs/People", "geometry_msgs/PoseArray"] = "people_msgs/People"
    """Message type of the person tracks topic."""
    ros_map_topic: str | None = None
    """``nav_msgs/OccupancyGrid`` in the odometry frame; unset: the map is accumulated from the scans."""
    ros_odom_frame: str = "odom"
    """Odometry frame (the planner's world frame on a ROS robot)."""
    ros_base_frame: str = "base_link"
    """The robot's base frame (odometry's child frame, the stamped command's frame)."""
    ros_laser_frame: str = "laser"
    """The laser scan's frame (assumed at the base frame's origin, facing forward)."""
    ros_stale_after_s: float = Field(default=0.5, ge=0.05, le=5.0)
    """Scan or odometry older than this puts the robot on hold until an explicit resume [s]."""
    ros_clock_jump_s: float = Field(default=1.0, ge=0.1, le=60.0)
    """A stamp running ahead of the local clock by more than this (or going back) holds the robot [s]."""
    ros_connect_timeout_s: float = Field(default=5.0, ge=0.5, le=60.0)
    """Longest wait for rosbridge and the first scan and odometry at start [s]."""
    ros_throttle_ms: int = Field(default=0, ge=0, le=1000)
    """rosbridge ``throttle_rate`` of the subscriptions [ms] (0: every message)."""

    @field_validator("allowed_origins", mode="before")
    @classmethod
    def _origins_from_json(cls, value: Any) -> Any:
        if not isinstance(value, str):
            return value
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(
                'must be a JSON list of origins, e.g. ["https://console.lab:9000"]'
            ) from None

    @field_validator("can_interface")
    @classmethod
    def _known_interface(cls, value: str) -> str:
        import can

        if value not in can.VALID_INTERFACES:
            raise ValueError(
                f"unknown python-can interface {value!r}; valid: {', '.join(sorted(can.VALID_INTERFACES))}"
            )
        return value

    @field_validator("left_sign", "right_sign")
    @classmethod
    def _unit_sign(cls, value: int) -> int:
        if value not in (-1, 1):
            raise ValueError(f"must be 1 or -1, got {value}")
        return value

    @model_validator(mode="after")
    def _distinct_nodes(self) -> Settings:
        if self.odrive_left_node == self.odrive_right_node:
            raise ValueError(
                f"{env_name('odrive_left_node')} and {env_name('odrive_right_node')} must differ "
                f"(both {self.odrive_left_node})"
            )
        return self


def env_name(field: str) -> str:
    """The environment variable of a setting: ``tick_hz`` -> ``PEEKPASS_TICK_HZ``."""
    return f"{ENV_PREFIX}{field.upper()}"


def unknown_variables(environ: Mapping[str, str] | None = None) -> list[str]:
    """One message per ``PEEKPASS_*`` variable that names no setting, with the closest valid name.

    Args:
        environ: the environment to check (``os.environ`` when None).

    Returns: messages such as ``"PEEKPASS_V_MAX is not a setting (did you mean
    PEEKPASS_V_MAX_MPS?); it is ignored"``, sorted by variable name.
    """
    environ = os.environ if environ is None else environ
    valid = [env_name(f) for f in Settings.model_fields]
    messages = []
    for name in sorted(environ):
        upper = name.upper()
        if not upper.startswith(ENV_PREFIX) or upper in valid:
            continue
        # A dropped unit suffix (PEEKPASS_V_MAX for PEEKPASS_V_MAX_MPS) is the usual slip.
        close = [v for v in valid if v.startswith(upper + "_")][:1]
        if not close:
            # Compare without the common prefix, which would make every name look close.
            stems = {v.removeprefix(ENV_PREFIX): v for v in valid}
            found = difflib.get_close_matches(upper.removeprefix(ENV_PREFIX), list(stems), n=1, cutoff=0.6)
            close = [stems[f] for f in found]
        hint = f" (did you mean {close[0]}?)" if close else ""
        messages.append(f"{name} is not a setting{hint}; it is ignored")
    return messages


def warn_unknown_variables(
    environ: Mapping[str, str] | None = None, stream: TextIO | None = None, prefix: str = ""
) -> list[str]:
    """Warn about each message of ``unknown_variables``; returns them.

    Each is written to ``stream`` (with ``prefix``) when one is given, and
    logged as a warning when logging is configured (with no handler at all,
    logging's last-resort handler would print it to stderr a second time).
    """
    messages = unknown_variables(environ)
    for message in messages:
        if stream is not None:
            print(f"{prefix}{message}", file=stream)
        if stream is None or log.hasHandlers():
            log.warning("%s", message)
    return messages


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe_error(exc: ValidationError, flags: Mapping[str, str] | None = None) -> str:
    """One line naming each bad setting (its flag, or its environment variable) and why.

    Args:
        exc: the error raised while building ``Settings``.
        flags: field name -> command-line flag, for values given as flags.
    """
    flags = flags or {}
    parts = []
    for error in exc.errors():
        loc = error.get("loc", ())
        field = str(loc[0]) if loc else ""
        if field in flags:
            where = flags[field]
        elif field in Settings.model_fields:
            where = env_name(field)
        else:
            where = "settings"
        message = str(error.get("msg", "invalid"))
        if message.startswith("Value error, "):
            message = message.removeprefix("Value error, ")
        elif field != "token" and "input" in error:
            message += f", got {_short(error['input'])}"
        parts.append(f"{where}: {message}")
    return "; ".join(parts).replace("\n", " ")
