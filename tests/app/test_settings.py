"""Settings: every one settable from its ``PEEKPASS_*`` variable, bounded, and refused in one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from pydantic import SecretStr, ValidationError

from app.settings import Settings, describe_error, env_name, unknown_variables
from tests.marks import first_fast

#: field -> (environment string, parsed value); every value differs from the default.
ENV_VALUES: dict[str, tuple[str, Any]] = {
    "host": ("0.0.0.0", "0.0.0.0"),
    "port": ("9001", 9001),
    "http_max_connections": ("128", 128),
    "http_header_timeout_s": ("2.5", 2.5),
    "http_rate_per_s": ("40", 40.0),
    "http_burst": ("20", 20),
    "estop_listener": ("false", False),
    "estop_host": ("::1", "::1"),
    "estop_port": ("9002", 9002),
    "token": ("k3Jd9-qL2xV7pR4m", "k3Jd9-qL2xV7pR4m"),
    "allowed_origins": ('["https://console.lab:9000"]', ["https://console.lab:9000"]),
    "docs": ("false", False),
    "data_dir": ("/tmp/peekpass-settings-test", Path("/tmp/peekpass-settings-test")),
    "store": ("false", False),
    "record": ("false", False),
    "recordings_max_mb": ("250", 250.0),
    "replay_max_chunk_mb": ("16", 16.0),
    "replay_max_file_mb": ("500", 500.0),
    "foxglove_port": ("8765", 8765),
    "tuning_workers": ("2", 2),
    "tuning_nice": ("19", 19),
    "tuning_cluster": ("tcp://127.0.0.1:8786", "tcp://127.0.0.1:8786"),
    "backend": ("can", "can"),
    "scenario": ("hallway-25", "hallway-25"),
    "seed": ("7", 7),
    "crowd_model": ("jupedsim", "jupedsim"),
    "planner": ("nopeek", "nopeek"),
    "predictor": ("resmix", "resmix"),
    "rear_model": ("yield", "yield"),
    "demo": ("0", False),
    "mission_queue_max": ("50", 50),
    "tick_hz": ("12.5", 12.5),
    "realtime": ("false", False),
    "planner_process": ("false", False),
    "planner_timeout_s": ("1.5", 1.5),
    "degrade": ("false", False),
    "stream_candidates": ("5", 5),
    "stream_samples": ("3", 3),
    "stream_psi": ("10", 10),
    "stream_front": ("50", 50),
    "stream_time_stride": ("3", 3),
    "grid_period_s": ("2.5", 2.5),
    "v_max_mps": ("1.0", 1.0),
    "omega_max_radps": ("1.2", 1.2),
    "accel_max_mps2": ("1.5", 1.5),
    "ang_accel_max_radps2": ("4", 4.0),
    "command_timeout_s": ("0.3", 0.3),
    "teleop_timeout_s": ("0.4", 0.4),
    "separation_gain_per_s": ("1.0", 1.0),
    "separation_min_m": ("0.3", 0.3),
    "teleop_v_max_mps": ("0.8", 0.8),
    "failsafe": ("false", False),
    "hidden_speed_bound_mps": ("2.0", 2.0),
    "viser": ("false", False),
    "viser_host": ("::1", "::1"),
    "viser_port": ("9080", 9080),
    "can_interface": ("socketcan", "socketcan"),
    "can_channel": ("can0", "can0"),
    "can_bitrate": ("1000000", 1_000_000),
    "odrive_left_node": ("3", 3),
    "odrive_right_node": ("4", 4),
    "wheel_radius_m": ("0.1", 0.1),
    "track_width_m": ("0.5", 0.5),
    "gear_ratio": ("4", 4.0),
    "left_sign": ("-1", -1),
    "right_sign": ("+1", 1),
    "fake_odrive": ("true", True),
    "ros_rosbridge": ("ws://robot.lab:9091", "ws://robot.lab:9091"),
    "ros_distro": ("jazzy", "jazzy"),
    "ros_scan_topic": ("/front/scan", "/front/scan"),
    "ros_odom_topic": ("/wheel/odom", "/wheel/odom"),
    "ros_cmd_vel_topic": ("/nav/cmd_vel", "/nav/cmd_vel"),
    "ros_cmd_vel_stamped": ("true", True),
    "ros_people_topic": ("/people", "/people"),
    "ros_people_type": ("geometry_msgs/PoseArray", "geometry_msgs/PoseArray"),
    "ros_people": ("none", "none"),
    "ros_map_topic": ("/map", "/map"),
    "ros_odom_frame": ("odom_wheel", "odom_wheel"),
    "ros_base_frame": ("base_footprint", "base_footprint"),
    "ros_laser_frame": ("base_scan", "base_scan"),
    "ros_stale_after_s": ("0.3", 0.3),
    "ros_clock_jump_s": ("2", 2.0),
    "ros_connect_timeout_s": ("10", 10.0),
    "ros_throttle_ms": ("50", 50),
}


@pytest.fixture
def clean_env(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    for name in list(os.environ):
        if name.upper().startswith("PEEKPASS_"):
            monkeypatch.delenv(name)
    return monkeypatch


def test_the_table_covers_every_setting() -> None:
    assert sorted(ENV_VALUES) == sorted(Settings.model_fields), "add the new setting to ENV_VALUES"


@pytest.mark.parametrize("field", sorted(Settings.model_fields))
def test_every_setting_is_read_from_its_variable(field: str, clean_env: pytest.MonkeyPatch) -> None:
    text, expected = ENV_VALUES[field]
    clean_env.setenv(env_name(field), text)
    value = getattr(Settings(), field)
    if isinstance(value, SecretStr):
        value = value.get_secret_value()
    assert value == expected
    assert value != Settings.model_fields[field].get_default(call_default_factory=True)


def test_all_settings_at_once(clean_env: pytest.MonkeyPatch) -> None:
    for field, (text, _) in ENV_VALUES.items():
        clean_env.setenv(env_name(field), text)
    s = Settings()
    assert (s.left_sign, s.right_sign, s.odrive_left_node, s.odrive_right_node) == (-1, 1, 3, 4)


@pytest.mark.parametrize(
    ("field", "text"),
    [
        ("separation_gain_per_s", "1e9"),
        ("accel_max_mps2", "1e9"),
        ("ang_accel_max_radps2", "1e12"),
        ("v_max_mps", "1e3"),
        ("teleop_v_max_mps", "50"),
        ("separation_min_m", "-0.1"),
        ("hidden_speed_bound_mps", "0"),
        ("hidden_speed_bound_mps", "1e3"),
        ("command_timeout_s", "0"),
        ("teleop_timeout_s", "60"),
        ("tick_hz", "inf"),
        ("tick_hz", "nan"),
        ("grid_period_s", "1e6"),
        ("can_bitrate", "1e9"),
        ("wheel_radius_m", "10"),
        ("track_width_m", "0"),
        ("gear_ratio", "1e6"),
        ("seed", "-5"),
        ("left_sign", "2"),
        ("right_sign", "0"),
        ("scenario", "mars"),
        ("planner", "warp"),
        ("can_interface", "bogus"),
        ("allowed_origins", "http://x"),
        ("ros_rosbridge", "http://robot:9090"),
        ("ros_distro", "noetic"),
        ("ros_stale_after_s", "0"),
    ],
)
def test_out_of_bounds_values_are_refused(field: str, text: str, clean_env: pytest.MonkeyPatch) -> None:
    clean_env.setenv(env_name(field), text)
    with pytest.raises(ValidationError) as info:
        Settings()
    assert describe_error(info.value).startswith(f"{env_name(field)}: ")


def test_every_numeric_setting_has_both_bounds() -> None:
    unbounded = []
    for name, info in Settings.model_fields.items():
        if info.annotation not in (int, float) or name in ("left_sign", "right_sign"):
            continue
        kinds = {type(m).__name__ for m in info.metadata}
        if not ({"Ge", "Gt"} & kinds and {"Le", "Lt"} & kinds):
            unbounded.append(name)
    assert unbounded == []


def test_the_same_node_for_both_wheels_is_refused() -> None:
    with pytest.raises(ValidationError, match="must differ"):
        Settings(odrive_left_node=2, odrive_right_node=2)


def test_misspelt_variables_name_the_closest_setting() -> None:
    env = {"PEEKPASS_V_MAX": "2", "peekpass_tick_hz": "5", "PEEKPASS_SEPARATION_GAIN": "1",
           "PEEKPASS_ZZZZZZ": "1", "HOME": "/root"}
    assert unknown_variables(env) == [
        "PEEKPASS_SEPARATION_GAIN is not a setting (did you mean PEEKPASS_SEPARATION_GAIN_PER_S?); it is ignored",
        "PEEKPASS_V_MAX is not a setting (did you mean PEEKPASS_V_MAX_MPS?); it is ignored",
        "PEEKPASS_ZZZZZZ is not a setting; it is ignored",
    ]


# -- ``peekpass serve`` start-up, in a child process ---------------------------------------


def _serve(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if not k.upper().startswith("PEEKPASS_")}
    base.update({"PEEKPASS_VISER": "false", "PEEKPASS_STORE": "false", "PEEKPASS_PORT": "0"})
    base.update(env)
    return subprocess.run(
        [sys.executable, "-m", "app.cli", "serve", *args],
        env=base, capture_output=True, text=True, timeout=60,
    )


@pytest.mark.parametrize(
    ("variable", "text", "why"),
    first_fast([
        ("PEEKPASS_SCENARIO", "mars", "unknown scenario 'mars'"),
        ("PEEKPASS_SEED", "-5", "greater than or equal to 0"),
        ("PEEKPASS_TICK_HZ", "inf", "finite number"),
        ("PEEKPASS_CAN_INTERFACE", "bogus", "unknown python-can interface 'bogus'"),
        ("PEEKPASS_ALLOWED_ORIGINS", "http://x", "must be a JSON list"),
        ("PEEKPASS_SEPARATION_GAIN_PER_S", "1e9", "less than or equal to 5"),
        ("PEEKPASS_LEFT_SIGN", "2", "must be 1 or -1"),
    ]),
)
def test_serve_refuses_a_bad_value_in_one_line(variable: str, text: str, why: str) -> None:
    done = _serve({variable: text})
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"peekpass serve: error: {variable}: ") and why in lines[0]
    assert "Traceback" not in done.stderr


def test_serve_names_the_flag_when_a_flag_is_bad() -> None:
    done = _serve({}, "--scenario", "mars")
    assert done.returncode == 2
    from sim.scenarios import SCENARIOS

    assert done.stderr.splitlines() == [
        f"peekpass serve: error: --scenario: unknown scenario 'mars'; valid: {', '.join(SCENARIOS)}"
    ]


def test_serve_warns_about_a_misspelt_variable() -> None:
    done = _serve({"PEEKPASS_V_MAX": "2", "PEEKPASS_SEED": "-1"})
    assert done.returncode == 2
    assert done.stderr.splitlines()[0] == (
        "peekpass serve: warning: PEEKPASS_V_MAX is not a setting (did you mean PEEKPASS_V_MAX_MPS?); "
        "it is ignored"
    )
