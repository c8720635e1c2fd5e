"""One contract, three backends: the simulator, the CAN drive (fake ODrive nodes + simulated world)
and the ROS 2 link (the test rosbridge server and its simulated robot, ``fake_rosbridge``).

Like python-can's back-to-back tests, the same behaviour is required of both:
lifecycle, context manager, observation shapes, non-finite commands become a
stop, time advances, status (a ``DriveState``), idempotent close, and the
episode and ground-truth members the app reads (the CAN backend forwards them
to its simulated world). Hardware alone (the CAN backend on an open floor)
keeps the base class's defaults: no episode, no metrics, ``truth()`` is None.
On the CAN and ROS backends the robot really moves (wall-clock time through the
fake motors, or the fake robot's odometry), so "driving" waits in real time as
well as advancing the world. The ROS backend has no simulated world: it runs
the lifecycle, observation, command, status and goal tests (``any_backend``),
not the episode and ground-truth ones.
"""

from __future__ import annotations

import ast
import contextlib
import math
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from backend import (
    BackendError,
    BackendInitError,
    BackendNotSupported,
    DriveState,
    DriveStatus,
    GroundTruth,
    RobotBackend,
    UnknownBackendError,
    backend_class,
)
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


@pytest.fixture(params=["sim", "can", "ros"])
def any_backend(request: pytest.FixtureRequest) -> Iterator[RobotBackend]:
    """Every backend, the ROS link included (its rosbridge server and robot live as long as the test)."""
    with contextlib.ExitStack() as stack:
        if request.param == "ros":
            from drivers.ros.backend import RosBackend
            from drivers.ros.config import RosConfig
            from tests.drivers.fake_rosbridge import FakeRobot, FakeRosbridge

            bridge = stack.enter_context(FakeRosbridge())
            stack.enter_context(FakeRobot(bridge))
            # a generous stale limit: these tests check the contract, not the holds (test_ros_backend)
            be: RobotBackend = RosBackend(RosConfig(rosbridge=bridge.url, stale_after_s=3.0))
        else:
            be = make_backend(request.param)
        stack.callback(be.close)
        yield be


def drive_for(
    backend: RobotBackend, command: Command, seconds: float, dt: float = 0.05
) -> Observation:
    """Send ``command`` every ``dt`` for ``seconds`` (in real time on hardware)."""
    steps = int(round(seconds / dt))
    for _ in range(steps):
        backend.send(command)
        backend.advance(dt)
        if backend.name in ("can", "ros"):
            time.sleep(dt)
    return backend.observe()


def test_registry_names_both_backends() -> None:
    assert backend_class("sim").__name__ == "SimBackend"
    assert backend_class("can").__name__ == "OdriveBackend"
    assert backend_class("ros").__name__ == "RosBackend"
    with pytest.raises(UnknownBackendError, match="valid backends: can, ros, sim"):
        backend_class("serial")


def test_only_hardware_asks_for_a_simulated_world() -> None:
    assert backend_class("sim").uses_world is False
    assert backend_class("can").uses_world is True
    assert backend_class("ros").uses_world is False


def test_lifecycle_start_is_idempotent(any_backend: RobotBackend) -> None:
    any_backend.start()
    any_backend.start()
    assert isinstance(any_backend.observe(), Observation)


def test_context_manager_opens_and_closes(any_backend: RobotBackend) -> None:
    with any_backend as be:
        assert be is any_backend
        be.observe()
    assert any_backend.status().state is DriveState.CLOSED
    with pytest.raises(BackendError):
        any_backend.observe()
    with pytest.raises(BackendError):
        any_backend.start()


def test_observation_shapes(any_backend: RobotBackend) -> None:
    obs = any_backend.observe()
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


def test_forward_command_moves_the_robot_forward(any_backend: RobotBackend) -> None:
    start = any_backend.observe().robot
    obs = drive_for(any_backend, Command(0.5, 0.0), 0.6)
    assert obs.robot.x_m - start.x_m > 0.1
    assert abs(obs.robot.y_m - start.y_m) < 0.05
    assert obs.robot.v_mps > 0.3


def test_non_finite_command_becomes_a_stop(any_backend: RobotBackend) -> None:
    drive_for(any_backend, Command(0.5, 0.0), 0.4)
    obs = drive_for(any_backend, Command(math.nan, 1.0), 1.0)
    assert abs(obs.robot.v_mps) < 0.05
    assert abs(obs.robot.omega_radps) < 0.05
    obs = drive_for(any_backend, Command(0.2, math.inf), 0.3)
    assert abs(obs.robot.v_mps) < 0.05


def test_advance_moves_time_on(backend: RobotBackend) -> None:
    t0 = backend.observe().time_s
    backend.advance(0.25)
    backend.advance(0.25)
    assert backend.observe().time_s == pytest.approx(t0 + 0.5, abs=1e-6)


def test_status_is_healthy_and_reset_is_harmless(any_backend: RobotBackend) -> None:
    any_backend.start()
    status = any_backend.status()
    assert isinstance(status, DriveStatus)
    assert status.state in (DriveState.READY, DriveState.IDLE) and not status.faulted
    any_backend.reset_faults()
    assert not any_backend.status().faulted


def test_close_is_idempotent(any_backend: RobotBackend) -> None:
    any_backend.start()
    any_backend.close()
    any_backend.close()
    assert any_backend.status().state is DriveState.CLOSED
    assert any_backend.status().faults == ()


def test_world_attributes_match_on_both(backend: RobotBackend) -> None:
    """The app reads hallway size, episode and humans from either backend the same way."""
    backend.start()
    assert backend.hallway_length_m == pytest.approx(25.0)
    assert backend.hallway_width_m is not None and backend.hallway_width_m > 0.0
    assert (backend.scenario_name, backend.seed) == ("hallway-25", 3)
    assert backend.done is False and backend.outcome is None
    metrics = backend.metrics()
    assert isinstance(metrics, dict) and metrics["scenario"] == "hallway-25"


def test_truth_is_typed_ground_truth_on_both(backend: RobotBackend) -> None:
    backend.start()
    truth = backend.truth()
    assert isinstance(truth, GroundTruth)
    n = len(truth.humans_W)
    assert n > 0
    assert truth.humans_W.shape == (n, 2) and truth.velocities_W.shape == (n, 2)
    assert truth.radii_m.shape == (n,) and bool(np.all(truth.radii_m > 0.0))


def test_set_goal_reaches_the_observation(any_backend: RobotBackend) -> None:
    any_backend.set_goal((10.0, 0.5))
    goal = any_backend.observe().goal_W
    assert goal is not None and tuple(goal) == pytest.approx((10.0, 0.5))
    any_backend.set_goal(None)
    assert any_backend.observe().goal_W is None


def test_reset_starts_a_new_episode_with_the_seed_asked_for(backend: RobotBackend) -> None:
    backend.start()
    backend.advance(0.5)
    backend.reset(seed=4)
    assert backend.seed == 4 and backend.scenario_name == "hallway-25"
    assert backend.observe().time_s == pytest.approx(0.0)
    assert backend.done is False


def test_hardware_alone_keeps_the_base_defaults() -> None:
    """The CAN backend on an open floor: no episode, no metrics, no ground truth."""
    from drivers.odrive import OdriveBackend, OdriveConfig
    from drivers.world import OpenFloorWorld

    config = OdriveConfig(channel=f"contract-{uuid.uuid4().hex[:8]}", fake_odrive=True)
    with OdriveBackend(config, world=OpenFloorWorld()) as drive:
        assert drive.truth() is None and drive.metrics() == {}
        assert (drive.done, drive.outcome, drive.seed, drive.scenario_name) == (False, None, None, None)
        assert (drive.hallway_length_m, drive.hallway_width_m) == (None, None)
        drive.set_goal((5.0, 0.0))  # harmless: nothing judges the goal
        assert drive.goal_reached is None  # the mission controller checks the pose itself
        with pytest.raises(BackendNotSupported, match="no simulated world"):
            drive.reset(seed=1)
        assert drive.status().state in (DriveState.READY, DriveState.IDLE)


def test_drive_state_is_an_enum_and_text_is_checked() -> None:
    assert DriveStatus().state is DriveState.READY
    assert DriveStatus(state="fault", faults=("x",)).state is DriveState.FAULT  # type: ignore[arg-type]
    assert [s.value for s in DriveState] == ["ready", "idle", "fault", "closed"]
    with pytest.raises(ValueError):
        DriveStatus(state="broken")  # type: ignore[arg-type]


def test_ground_truth_rows_must_agree() -> None:
    with pytest.raises(ValueError, match="rows disagree"):
        GroundTruth(np.zeros((2, 2)), np.zeros(3), np.zeros((2, 2)))


def test_from_settings_builds_the_sim_for_the_settings_scenario() -> None:
    sim = backend_class("sim").from_settings(SimpleNamespace(scenario="overtake", seed=5, crowd_model="social-force"))
    assert (sim.scenario_name, sim.seed) == ("overtake", 5)


def test_a_backend_without_from_settings_says_so() -> None:
    class Bare(RobotBackend):
        name = "bare"

        def _observe(self) -> Observation:
            raise NotImplementedError

        def _send(self, command: Command) -> None:
            pass

    with pytest.raises(BackendInitError, match="bare backend cannot be built from settings"):
        Bare.from_settings(SimpleNamespace())
    bare = Bare()
    assert bare.truth() is None and bare.metrics() == {} and bare.done is False
    with pytest.raises(BackendNotSupported):
        bare.reset()


def _probes(path: Path) -> list[str]:
    """``getattr(x, ...)`` calls in ``path`` whose object ``x`` names a backend or world."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr":
            target = ast.unparse(node.args[0]).lower()
            if "backend" in target or "world" in target:
                found.append(f"{path}:{node.lineno}: getattr({target}, ...)")
    return found


def test_nothing_probes_a_backend_with_getattr() -> None:
    """Every member the app uses is on ``RobotBackend``: no ``getattr`` on a backend or world."""
    root = Path(__file__).resolve().parents[2]
    probes = [p for pkg in ("app", "drivers") for f in sorted((root / pkg).rglob("*.py")) for p in _probes(f)]
    assert probes == []


@pytest.mark.parametrize("kind", ["sim", "can"])
def test_a_reached_mission_goal_is_reported_and_the_episode_goes_on(kind: str) -> None:
    """The world built for ``serve`` (goals as missions) judges arrival; the CAN backend forwards it."""
    world = sim_backend.SimBackend("hallway-25", seed=3, missions=True)
    if kind == "sim":
        backend: RobotBackend = world
    else:
        from drivers.odrive import OdriveBackend, OdriveConfig

        config = OdriveConfig(channel=f"contract-{uuid.uuid4().hex[:8]}", fake_odrive=True)
        backend = OdriveBackend(config, world=world)
    with backend:
        here = backend.observe().robot
        assert backend.goal_reached is False
        backend.set_goal((here.x_m + 0.2, here.y_m), 0.5)
        backend.send(Command.stop())
        backend.advance(0.05)
        assert backend.goal_reached is True and backend.done is False
        assert backend.metrics()["success"] is True
        backend.set_goal((here.x_m + 5.0, here.y_m), 0.5)
        assert backend.goal_reached is False and backend.metrics()["success"] is False
