"""The app over the real simulator backend (default settings, viser off)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from tests.app.conftest import fast_settings, wait_for

pytest.importorskip("sim.backend")


@pytest.fixture(scope="module")
def sim_app() -> Iterator[tuple[TestClient, Runtime]]:
    settings = fast_settings(planner="follow", tick_hz=10.0, planner_process=True)
    runtime = Runtime(settings)
    with TestClient(create_app(settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.seq >= 3, timeout_s=10.0)
        yield client, runtime


def test_default_start_is_hallway_50_with_a_demo_mission(sim_app: tuple[TestClient, Runtime]) -> None:
    client, runtime = sim_app
    state = client.get("/api/state").json()
    assert state["backend"] == "sim" and state["scenario"] == "hallway-50"
    assert state["mission"]["demo"] and state["mission"]["goal"]["x"] == pytest.approx(49.0)
    x0 = state["robot"]["x"]
    wait_for(lambda: client.get("/api/state").json()["robot"]["x"] > x0 + 0.2, timeout_s=5.0)
    assert "hallway-50" in client.get("/api/scenarios").json()["scenarios"]
    assert "follow" in client.get("/api/planner").json()["available"]


def test_goal_validation_against_the_simulated_hallway(sim_app: tuple[TestClient, Runtime]) -> None:
    client, runtime = sim_app
    r = client.post("/api/missions", json={"goal": {"x": 60.0, "y": 0.0}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "goal", "x"]
    r = client.post("/api/missions", json={"goal": {"x": 10.0, "y": -2.0}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "goal", "y"]
    obs = runtime.snapshot.obs
    assert obs is not None
    xs, ys = obs.grid.cell_centres()
    half = runtime.hallway()[1] / 2  # type: ignore[index]
    rows, cols = np.nonzero(obs.static_occupied & (np.abs(ys) <= half)[:, None])
    if len(rows):
        goal = {"x": float(xs[cols[0]]), "y": float(ys[rows[0]])}
        r = client.post("/api/missions", json={"goal": goal})
        assert r.status_code == 422 and "wall" in r.json()["detail"][0]["msg"]


def test_sim_reset_and_unknown_scenario(sim_app: tuple[TestClient, Runtime]) -> None:
    client, runtime = sim_app
    r = client.post("/api/sim/reset", json={"scenario": "hallway-25", "human_speed": 0.5, "seed": 3})
    assert r.status_code == 200 and r.json()["scenario"] == "hallway-25"
    wait_for(lambda: client.get("/api/state").json()["scenario"] == "hallway-25")
    assert runtime.hallway() == (25.0, pytest.approx(3.0))
    r = client.post("/api/sim/reset", json={"scenario": "moon-base"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "scenario"]


def test_stream_over_the_simulator(sim_app: tuple[TestClient, Runtime]) -> None:
    client, _ = sim_app
    with client.websocket_connect("/ws/stream") as ws:
        kinds = [ws.receive_json()["type"] for _ in range(4)]
    assert "grid" in kinds and "frame" in kinds
