"""A taken port: ``peekpass serve`` and ``peekpass replay`` exit 2 with one line naming the flag.

Each test takes a port with a socket it binds and listens on (127.0.0.1), then
runs the command in a subprocess, bounded in time.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from experiments.episode import run_episode
from recording.episode import EpisodeRecorder
from tests.marks import first_fast

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def taken() -> Iterator[int]:
    """A 127.0.0.1 port this test holds (bound and listening)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        yield int(s.getsockname()[1])


def _env(**variables: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.upper().startswith("PEEKPASS_")}
    env.update({"PEEKPASS_STORE": "false", "PEEKPASS_PORT": "0", "PEEKPASS_VISER_PORT": "0",
                "PEEKPASS_ESTOP_PORT": "0", "PYTHONPATH": str(ROOT)})
    env.update(variables)
    return env


def _serve(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "app.cli", "serve", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("flag", "variable", "what"),
    first_fast([
        ("--port", "PEEKPASS_PORT", "the dashboard (API)"),
        ("--viser-port", "PEEKPASS_VISER_PORT", "the 3D view (viser)"),
        ("--estop-port", "PEEKPASS_ESTOP_PORT", "the reserved e-stop listener"),
    ]),
)
def test_serve_on_a_taken_port_exits_2_with_one_line_naming_the_flag(
        taken: int, flag: str, variable: str, what: str) -> None:
    for done in (_serve(_env(), flag, str(taken)), _serve(_env(**{variable: str(taken)}))):
        assert done.returncode == 2, done.stderr
        lines = done.stderr.splitlines()
        assert lines == [f"peekpass serve: error: port {taken} on 127.0.0.1 for {what} is in use: "
                         f"choose another with {flag} or {variable}"], done.stderr
        assert done.stdout == ""  # no URL printed for a server that never ran


def test_two_settings_naming_one_port_are_refused_on_the_second() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    done = _serve(_env(), "--port", str(port), "--estop-port", str(port))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"peekpass serve: error: port {port} on 127.0.0.1 for the reserved e-stop listener is in use: "
        "choose another with --estop-port or PEEKPASS_ESTOP_PORT"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ports") / "run.mcap"
    hook = EpisodeRecorder(path)
    try:
        run_episode("hallway-25", "peek", seed=1, max_time_s=1.0, on_tick=hook)
    finally:
        hook.close()
    return path


def test_replay_on_a_taken_port_prints_no_url_and_exits_2(taken: int, recording: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "app.cli", "replay", str(recording), "--port", str(taken)],
                          env=_env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.splitlines() == [
        f"peekpass replay: error: port {taken} on 127.0.0.1 for the replay page is in use: "
        "choose another with --port"]


def test_replay_prints_the_url_it_serves(recording: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "replay", str(recording), "--port", "0"],
                            env=_env(), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # printed once the socket listens
        url = line.split(" on ", 1)[1].strip()
        assert url.startswith("http://127.0.0.1:") and not url.startswith("http://127.0.0.1:0/")
        answer = None
        for _ in range(50):  # uvicorn may still be starting: the socket queues the request
            try:
                answer = httpx.get(url, timeout=5.0)
                break
            except httpx.TransportError:
                time.sleep(0.1)
        assert answer is not None and answer.status_code == 200 and "replay" in answer.text
    finally:
        proc.terminate()
        proc.wait(timeout=20)
