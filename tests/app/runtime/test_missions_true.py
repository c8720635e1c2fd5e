"""Missions over REST on the real simulator, as ``peekpass serve`` builds it (goals as missions).

Issue 28 item 2: a mission ends ``succeeded`` exactly when its goal is
reached and ``failed`` with the episode's reason otherwise (never
``failed``/``success``); queued goals run in order in the same running world,
each stored with its own metrics; a collision or a timeout still needs a
reset (409); demo laps are stored as what they were; the demo can be turned
back on. The loop runs unpaced (``realtime=False``: 0.05 s of simulated time
per tick, as fast as the machine goes) on the simulator's clock (the governor's
ramps and timeouts count simulated seconds too), so what happens does not
depend on the machine's speed; wall time is only a liveness bound.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from sim.backend import SimBackend
from sim.scenarios import HumanSpec, Scenario
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner
from tests.scenes import placed_scenario

#: a walker in the other lane, walking away: the world visibly moves, nobody is in the way
WALKER = HumanSpec(x_m=6.0, y_m=0.75, direction=1, speed_mps=0.8, lane_y_m=0.75)
LANE_Y = -0.75  # the robot's lane in ``placed_scenario``
#: the scenario's time limit, counted from each mission's activation [s]
LIMIT_S = 5.0


class SimClock:
    """Simulated seconds, monotonic across episode resets (the runtime's clock in these tests)."""

    def __init__(self, sim: SimBackend) -> None:
        self.sim = sim
        self.offset_s = 0.0
        self.last_s = 0.0

    def __call__(self) -> float:
        t = self.sim.time_s
        if t < self.last_s:  # a new episode started at 0
            self.offset_s += self.last_s
        self.last_s = t
        return self.offset_s + t


def serve(tmp_path: Path, scenario: Scenario, demo: bool = False, failsafe: bool = True) -> tuple[TestClient, Runtime]:
    settings = fast_settings(data_dir=tmp_path, demo=demo, realtime=False, tick_hz=20.0, failsafe=failsafe)
    sim = SimBackend(scenario, missions=True)
    runtime = Runtime(settings, backend=sim, planner=GoalPlanner(speed_mps=1.5), clock=SimClock(sim))
    return TestClient(create_app(settings, runtime=runtime)), runtime


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime]]:
    client, runtime = serve(tmp_path, placed_scenario((WALKER,), max_time_s=LIMIT_S))
    with client:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        yield client, runtime


def post(client: TestClient, x: float, y: float = LANE_Y, tolerance_m: float = 0.5) -> dict[str, Any]:
    r = client.post("/api/missions", json={"goal": {"x": x, "y": y}, "tolerance_m": tolerance_m})
    assert r.status_code == 201, r.text
    return dict(r.json())


def mission(client: TestClient, mission_id: str) -> dict[str, Any]:
    return dict(client.get(f"/api/missions/{mission_id}").json())


def finished(client: TestClient, mission_id: str) -> dict[str, Any]:
    wait_for(lambda: mission(client, mission_id)["status"] not in ("queued", "active"), timeout_s=20.0)
    return mission(client, mission_id)


def stored(client: TestClient) -> dict[str, dict[str, Any]]:
    """Stored runs by mission id."""
    client.app.state.store.flush()  # type: ignore[attr-defined]
    return {r["mission_id"]: r for r in client.get("/api/runs", params={"limit": 100}).json()["runs"]}


def test_queued_goals_succeed_in_order_in_a_running_world_each_with_its_own_metrics(
    served: tuple[TestClient, Runtime],
) -> None:
    client, runtime = served
    first, second = post(client, 6.0), post(client, 12.0)
    assert (first["status"], second["status"]) == ("active", "queued")
    one, two = finished(client, first["id"]), finished(client, second["id"])
    assert (one["status"], one["reason"]) == ("succeeded", "")
    assert (two["status"], two["reason"]) == ("succeeded", "")
    assert one["finished_s"] <= two["started_s"] <= two["finished_s"]

    runs = stored(client)
    a, b = runs[first["id"]]["metrics"], runs[second["id"]]["metrics"]
    assert runs[first["id"]]["status"] == runs[second["id"]]["status"] == "succeeded"
    for m in (a, b):
        assert m["success"] is True and m["outcome"] == "success"
        assert m["time_to_goal_s"] == m["elapsed_s"] > 1.0
    # each mission's metrics run from its own activation: 3.5 m from the start, then 6 m more
    assert a["path_length_m"] == pytest.approx(3.5, abs=0.3)
    assert b["path_length_m"] == pytest.approx(6.0, abs=0.3)
    assert a["time_to_goal_s"] != b["time_to_goal_s"]
    # together the two legs took longer than the time limit, each within its own
    assert a["time_to_goal_s"] + b["time_to_goal_s"] > LIMIT_S

    # the world keeps running after the last goal: time and the walker move on, no reset needed
    state = client.get("/api/state").json()
    assert state["mission"] is None and not runtime.backend.done
    t0, walker_x = state["time_s"], runtime.backend.humans_W[0, 0]  # type: ignore[attr-defined]
    wait_for(lambda: client.get("/api/state").json()["time_s"] > t0 + 1.0, timeout_s=10.0)
    assert runtime.backend.humans_W[0, 0] > walker_x + 0.5  # type: ignore[attr-defined]
    third = post(client, 16.0)
    assert third["status"] == "active"
    assert finished(client, third["id"])["status"] == "succeeded"


def test_a_timeout_fails_the_mission_and_goals_are_refused_until_a_reset(
    served: tuple[TestClient, Runtime],
) -> None:
    client, runtime = served
    near = post(client, 5.0)
    assert finished(client, near["id"])["status"] == "succeeded"
    far, queued = post(client, 24.0), post(client, 20.0)  # 18 m at 1.5 m/s: past the 5 s limit
    assert (finished(client, far["id"])["status"], mission(client, far["id"])["reason"]) == ("failed", "timeout")
    left = finished(client, queued["id"])
    assert left["status"] == "failed" and left["started_s"] is None
    assert left["reason"] == "not started: the episode ended (timeout); reset the simulation"
    r = client.post("/api/missions", json={"goal": {"x": 8.0, "y": LANE_Y}})
    assert r.status_code == 409
    assert r.json()["detail"] == "the episode has ended (timeout); reset the simulation first"
    runs = stored(client)
    assert runs[far["id"]]["metrics"]["success"] is False and runs[far["id"]]["outcome"] == "timeout"
    assert runs[queued["id"]]["metrics"] == {}
    assert client.post("/api/sim/reset", json={}).status_code == 200
    again = post(client, 6.0)
    assert finished(client, again["id"])["status"] == "succeeded"


def test_a_wall_collision_fails_the_mission_with_its_reason_and_needs_a_reset(tmp_path: Path) -> None:
    """The governor's fail-safe keeps the robot off walls (its contingencies' swept discs), so it is
    off here: a planner that drives into the wall."""
    client, runtime = serve(tmp_path, placed_scenario((WALKER,), max_time_s=LIMIT_S), failsafe=False)
    with client:
        wait_for(lambda: runtime.snapshot.seq >= 2, timeout_s=10.0)
        wall = post(client, 4.0, 1.4, tolerance_m=0.05)  # the centre cannot come within 0.05 m of it
        done = finished(client, wall["id"])
        assert (done["status"], done["reason"]) == ("failed", "collision")
        assert runtime.backend.outcome == "collision"
        r = client.post("/api/missions", json={"goal": {"x": 8.0, "y": LANE_Y}})
        assert r.status_code == 409 and "collision" in r.json()["detail"]
        assert stored(client)[wall["id"]]["metrics"]["collisions_wall"] == 1


def test_the_governor_keeps_a_planner_that_aims_at_the_wall_off_it(served: tuple[TestClient, Runtime]) -> None:
    client, runtime = served
    wall = post(client, 4.0, 1.4, tolerance_m=0.05)
    done = finished(client, wall["id"])
    assert (done["status"], done["reason"]) == ("failed", "timeout")
    assert stored(client)[wall["id"]]["metrics"]["collisions_wall"] == 0
    assert runtime.governor.failsafe_clips > 0


def test_demo_laps_are_stored_as_what_they_were(tmp_path: Path) -> None:
    client, runtime = serve(tmp_path, placed_scenario((), length_m=8.0, max_time_s=20.0), demo=True)
    with client:
        def laps() -> list[dict[str, Any]]:
            return [r for r in stored(client).values() if r["demo"] and r["status"] != "running"]

        wait_for(lambda: len(laps()) >= 2, timeout_s=30.0, step_s=0.1)
        for lap in laps():
            assert lap["status"] == "succeeded" and lap["outcome"] == "reached the goal"
            assert lap["metrics"]["success"] is True
            assert lap["metrics"]["time_to_goal_s"] == pytest.approx(lap["metrics"]["elapsed_s"])
            assert lap["metrics"]["time_to_goal_s"] > 1.0
        assert len({lap["metrics"]["seed"] for lap in laps()}) == len(laps())  # a fresh episode each lap


def test_the_demo_turns_back_on_after_a_goal(served: tuple[TestClient, Runtime]) -> None:
    client, runtime = served
    goal = post(client, 6.0)
    assert client.get("/api/state").json()["demo"] is False
    r = client.put("/api/demo", json={"on": True})
    assert r.status_code == 200 and r.json() == {"on": True}
    assert finished(client, goal["id"])["status"] == "succeeded"  # the operator's goal runs first

    def demo_active() -> bool:
        m = client.get("/api/state").json()["mission"]
        return m is not None and m["demo"] and m["status"] == "active"

    wait_for(demo_active, timeout_s=10.0)
    assert client.get("/api/state").json()["demo"] is True
    assert client.put("/api/demo", json={"on": "yes"}).status_code == 422
    assert client.put("/api/demo", json={"on": False}).json() == {"on": False}
