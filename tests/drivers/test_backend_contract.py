"""One contract, two backends: the simulator and the CAN drive (fake ODrive nodes + simulated world).

Like python-can's back-to-back tests, the same behaviour is required of both:
lifecycle, context manager, observation shapes, non-finite commands become a
stop, time advances, status, idempotent close. On the CAN backend the robot
really moves (wall-clock time through the fake motors), so "driving" waits in
real time as well as advancing the world.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Iterator

import numpy as np
import pytest

from drivers.base import BackendError, DriveStatus, RobotBackend, UnknownBackendError, backend_class
from planner.state import Command, HumanTrack, Observation

sim_backend = pytest.importorskip("sim.backend")


def make_backend(kind: str) -> RobotBackend:
    world = sim_backend.SimBackend("hallway-25", seed=3)
    if kind == "sim":
        return world
    from drivers.odrive import OdriveBackend, OdriveConfig

    config = OdriveConfig(channel=f"contract-{uuid.uuid4().hex[:8]}", fake_odrive=True)
    return OdriveBackend(config, world=world)


@pytest.fixture(params=["sim", "can"])
def backend(request: pytest.FixtureRequest) -> Iterator[RobotBackend]:
    be = make_backend(request.param)
    yield be
    be.close()


def drive_for(
    backend: RobotBackend, command: Command, seconds: float, dt: float = 0.05
) -> Observation:
    """Send ``command`` every ``dt`` for ``seconds`` (in real time on hardware)."""
    steps = int(round(seconds / dt))
    for _ in range(steps):
        backend.send(command)
        backend.advance(dt)
        if backend.name == "can":
            time.sleep(dt)
    return backend.observe()


def test_registry_names_both_backends() -> None:
    assert backend_class("sim").__name__ == "SimBackend"
    assert backend_class("can").__name__ == "OdriveBackend"
    with pytest.raises(UnknownBackendError, match="valid backends: can, sim"):
        backend_class("serial")


def test_lifecycle_start_is_idempotent(backend: RobotBackend) -> None:
    backend.start()
    backend.start()
    assert isinstance(backend.observe(), Observation)


def test_context_manager_opens_and_closes(backend: RobotBackend) -> None:
    with backend as be:
        assert be is backend
        be.observe()
    assert backend.status().state == "closed"
    with pytest.raises(BackendError):
        backend.observe()
    with pytest.raises(BackendError):
        backend.start()


def test_observation_shapes(backend: RobotBackend) -> None:
    obs = backend.observe()
    grid = obs.grid
    assert obs.static_occupied.shape == (grid.rows, grid.cols) == obs.visible.shape
    assert obs.static_occupied.dtype == bool and obs.visible.dtype == bool
    assert obs.laser_W.ndim == 2 and obs.laser_W.shape[1] == 2
    assert all(math.isfinite(v) for v in (obs.robot.x_m, obs.robot.y_m, obs.robot.theta_rad))
    assert bool(grid.contains(obs.robot.position_W))
    for track in obs.tracks:
        assert isinstance(track, HumanTrack)
        assert track.position_W.shape == (2,) and track.velocity_W.shape == (2,)
        assert track.history_W.ndim == 2 and track.history_W.shape[1] == 2
    assert obs.v_max_mps > 0.0


def test_forward_command_moves_the_robot_forward(backend: RobotBackend) -> None:
    start = backend.observe().robot
    obs = drive_for(backend, Command(0.5, 0.0), 0.6)
    assert obs.robot.x_m - start.x_m > 0.1
    assert abs(obs.robot.y_m - start.y_m) < 0.05
    assert obs.robot.v_mps > 0.3


def test_non_finite_command_becomes_a_stop(backend: RobotBackend) -> None:
    drive_for(backend, Command(0.5, 0.0), 0.4)
    obs = drive_for(backend, Command(math.nan, 1.0), 1.0)
    assert abs(obs.robot.v_mps) < 0.05
    assert abs(obs.robot.omega_radps) < 0.05
    obs = drive_for(backend, Command(0.2, math.inf), 0.3)
    assert abs(obs.robot.v_mps) < 0.05


def test_advance_moves_time_on(backend: RobotBackend) -> None:
    t0 = backend.observe().time_s
    backend.advance(0.25)
    backend.advance(0.25)
    assert backend.observe().time_s == pytest.approx(t0 + 0.5, abs=1e-6)


def test_status_is_healthy_and_reset_is_harmless(backend: RobotBackend) -> None:
    backend.start()
    status = backend.status()
    assert isinstance(status, DriveStatus)
    assert status.state in ("ready", "idle") and not status.faulted
    backend.reset_faults()
    assert not backend.status().faulted


def test_close_is_idempotent(backend: RobotBackend) -> None:
    backend.start()
    backend.close()
    backend.close()
    assert backend.status().state == "closed"
    assert backend.status().faults == ()


def test_world_attributes_match_on_both(backend: RobotBackend) -> None:
    """The app reads hallway size and humans from either backend the same way."""
    backend.start()
    assert backend.hallway_length_m == pytest.approx(25.0)
    humans = np.asarray(backend.humans_W)
    assert humans.ndim == 2 and humans.shape[1] == 2
    assert isinstance(backend.metrics(), dict)
