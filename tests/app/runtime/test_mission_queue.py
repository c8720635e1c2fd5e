"""The mission queue is capped: past ``mission_queue_max`` queued or active goals, a 409."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.runtime.missions import MissionQueue, QueueFull
from app.web.main import create_app
from tests.app.conftest import fast_settings
from tests.app.fakes import GoalPlanner, HallwayBackend


def test_the_queue_refuses_goals_past_its_cap_and_takes_them_again_when_one_finishes() -> None:
    queue = MissionQueue(max_pending=3)
    missions = [queue.add(float(i), 0.0, 0.5) for i in range(3)]
    with pytest.raises(QueueFull):
        queue.add(9.0, 0.0, 0.5)
    assert queue.pending_count() == 3
    queue.cancel(missions[1].mission_id)
    assert queue.add(9.0, 0.0, 0.5).mission_id == "m4"
    with pytest.raises(QueueFull):
        queue.add(9.0, 0.0, 0.5)


def test_the_default_cap_is_100_and_the_default_settings_use_it() -> None:
    assert MissionQueue().max_pending == 100
    assert fast_settings().mission_queue_max == 100


def test_post_past_the_cap_is_a_409_and_nothing_is_queued(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False, mission_queue_max=3),
                      backend=HallwayBackend(), planner=GoalPlanner(speed_mps=0.0))
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        goal = {"goal": {"x": 15.0, "y": 0.0}}
        ids = [client.post("/api/missions", json=goal).json()["id"] for _ in range(3)]
        refused = client.post("/api/missions", json=goal)
        assert refused.status_code == 409 and "queue is full" in refused.json()["detail"]
        assert len(client.get("/api/missions").json()) == 3
        assert client.delete(f"/api/missions/{ids[-1]}").status_code == 200
        assert client.post("/api/missions", json=goal).status_code == 201
        assert client.post("/api/missions", json=goal).status_code == 409
        statuses = [m["status"] for m in client.get("/api/missions").json()]
        assert statuses.count("active") == 1 and statuses.count("queued") == 2
