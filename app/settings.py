"""Application settings: one pydantic ``BaseSettings`` read from ``PEEKPASS_*`` variables.

The dashboard app serves the risk-aware peek-and-pass planner of Sharma & How,
"Look Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation
in Crowded Hallways". Settings are built inside ``create_app()`` (never at
import); ``peekpass serve`` flags override the environment.

The safety limits here are upper bounds set by whoever deploys the robot. No
REST or GUI parameter can loosen them: the governor reads them once at start.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/peekpass``, or ``~/.local/share/peekpass``."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "peekpass"


class Settings(BaseSettings):
    """Everything the server needs, with ``PEEKPASS_`` environment names.

    Attributes are grouped: server, runtime, safety governor, viser, CAN drive.
    """

    model_config = SettingsConfigDict(env_prefix="PEEKPASS_", extra="ignore", frozen=True)

    # -- server -------------------------------------------------------------
    host: str = "127.0.0.1"
    """Bind address of the HTTP server."""
    port: int = Field(default=8000, ge=0, le=65535)
    """HTTP port (0 picks a free one)."""

    # -- access and records (see app.security, app.store) ---------------------
    token: SecretStr | None = None
    """Access token (``PEEKPASS_TOKEN``); required to bind anything but loopback."""
    allowed_origins: list[str] = Field(default_factory=list)
    """Extra browser origins (``scheme://host:port``) allowed besides the server's own."""
    docs: bool | None = None
    """Serve /docs and the OpenAPI schema (None: only when bound to loopback)."""
    data_dir: Path = Field(default_factory=default_data_dir)
    """Where the run history database lives (``PEEKPASS_DATA_DIR``)."""
    store: bool = True
    """Record missions and run results in ``data_dir`` (tests may switch it off)."""

    # -- runtime ------------------------------------------------------------
    backend: Literal["sim", "can"] = "sim"
    """Robot backend name (see ``drivers.base.BACKENDS``)."""
    scenario: str = "hallway-50"
    """Simulator scenario at start."""
    seed: int = 0
    """Simulator seed at start."""
    planner: str = "peek"
    """Planner name at start; falls back to the first available one."""
    demo: bool = True
    """Start a demo mission to the far end of the hallway that restarts when done."""
    mission_queue_max: int = Field(default=100, ge=1, le=10_000)
    """Most queued or active missions; ``POST /api/missions`` past it is a 409."""
    tick_hz: float = Field(default=10.0, gt=0.0, le=100.0)
    """Control-loop rate [Hz]; the simulator advances in real time."""
    realtime: bool = True
    """Sleep to hold the tick rate (False: run ticks back to back, for tests)."""
    planner_process: bool = True
    """Run the planner in its own process so planning never holds the web server's GIL."""
    planner_timeout_s: float = Field(default=2.0, gt=0.0, le=30.0)
    """A planner process that does not answer a tick within this is restarted [s]."""
    stream_candidates: int = Field(default=12, ge=0, le=200)
    """Top-N candidate trajectories sent per stream frame."""
    stream_samples: int = Field(default=6, ge=0, le=100)
    """Predicted samples per human sent per stream frame (decimated)."""
    stream_psi: int = Field(default=40, ge=0, le=1000)
    """Hypothetical-human (Psi) rollouts sent per stream frame (decimated)."""
    stream_time_stride: int = Field(default=2, ge=1, le=10)
    """Send every n-th time step of predicted and Psi rollouts."""
    grid_period_s: float = Field(default=1.0, gt=0.0)
    """The costmap/visibility image is resent at least this often [s]."""

    # -- safety governor ----------------------------------------------------
    v_max_mps: float = Field(default=3.0, gt=0.0, le=10.0)
    """Absolute speed limit [m/s] (the robot profile may be lower)."""
    omega_max_radps: float = Field(default=2.5, gt=0.0, le=10.0)
    """Absolute turn-rate limit [rad/s]."""
    accel_max_mps2: float = Field(default=3.0, gt=0.0)
    """Linear acceleration limit [m/s^2] (braking to a stop is always allowed at this rate)."""
    ang_accel_max_radps2: float = Field(default=6.0, gt=0.0)
    """Angular acceleration limit [rad/s^2]."""
    command_timeout_s: float = Field(default=0.5, gt=0.0, le=5.0)
    """No fresh planner command for this long -> zero velocity [s]."""
    teleop_timeout_s: float = Field(default=0.5, gt=0.0, le=5.0)
    """A teleop command is valid for this long (hold-to-drive) [s]."""
    separation_gain_per_s: float = Field(default=1.5, gt=0.0)
    """k in v <= k * (d - d_min): speed allowed per metre of clearance [1/s]."""
    separation_min_m: float = Field(default=0.15, ge=0.0)
    """d_min: surface-to-surface clearance at which the robot must be stopped [m]."""
    teleop_v_max_mps: float = Field(default=1.5, gt=0.0)
    """Teleop speed limit [m/s]."""

    # -- viser 3D view ------------------------------------------------------
    viser: bool = True
    """Start the viser 3D view (tests switch it off)."""
    viser_host: str = "127.0.0.1"
    viser_port: int = Field(default=8080, ge=0, le=65535)

    # -- CAN drive (ODrive CAN Simple) ----------------------------------------
    can_interface: str = "virtual"
    """python-can interface name (socketcan, virtual, ...)."""
    can_channel: str = "peekpass"
    """python-can channel (e.g. can0)."""
    can_bitrate: int = Field(default=500_000, gt=0)
    odrive_left_node: int = Field(default=0, ge=0, le=63)
    odrive_right_node: int = Field(default=1, ge=0, le=63)
    wheel_radius_m: float = Field(default=0.08, gt=0.0)
    track_width_m: float = Field(default=0.45, gt=0.0)
    gear_ratio: float = Field(default=1.0, gt=0.0)
    """Motor turns per wheel turn."""
    left_sign: Literal[-1, 1] = 1
    right_sign: Literal[-1, 1] = -1
    fake_odrive: bool = False
    """Run fake ODrive nodes in-process on the virtual bus (no hardware)."""
