"""REST routes over the fake hallway: every route, bad input, teleop and e-stop behaviour."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from planner.state import Command
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import HallwayBackend


def error_locs(response) -> list[list[str | int]]:  # type: ignore[no-untyped-def]
    return [e["loc"] for e in response.json()["detail"]]


def test_health_and_openapi(client: TestClient) -> None:
    body = client.get("/api/health").json()
    assert body["status"] == "ok" and body["loop_running"] and body["seq"] >= 2
    assert body["viser_port"] is None
    paths = client.get("/openapi.json").json()["paths"]
    for path in ("/api/state", "/api/params", "/api/missions", "/api/teleop", "/api/estop"):
        assert path in paths
    assert client.get("/docs").status_code == 200


def test_index_page_is_served(client: TestClient) -> None:
    r = client.get("/")
    assert r.status_code == 200 and "<canvas" in r.text
    assert client.get("/static/app.js").status_code == 200


def test_state_reports_pose_mode_maneuver_mission_metrics(client: TestClient) -> None:
    wait_for(lambda: client.get("/api/state").json()["robot"]["x"] > 1.05)
    s = client.get("/api/state").json()
    assert s["mode"] == "auto" and s["estop"] is False
    assert s["maneuver"] == "CRUISE" and s["source"] == "planner"
    assert s["mission"]["demo"] is True and s["mission"]["status"] == "active"
    assert s["metrics"]["collisions"] == 0
    assert s["planner"] == "fake" and s["drive"]["state"] == "ready"


def test_params_patch_is_partial_and_versioned(client: TestClient, runtime: Runtime) -> None:
    before = client.get("/api/params").json()
    r = client.patch("/api/params", json={"alpha_peek": 0.05})
    assert r.status_code == 200
    after = r.json()
    assert after["params"]["alpha_peek"] == 0.05
    assert after["params"]["eps_peek"] == before["params"]["eps_peek"]
    assert after["version"] == before["version"] + 1
    wait_for(lambda: runtime.snapshot.params["alpha_peek"] == 0.05, timeout_s=1.0)


def test_params_bad_input_is_422_naming_the_field(client: TestClient) -> None:
    r = client.patch("/api/params", json={"alpha_peek": 2})
    assert r.status_code == 422 and ["body", "alpha_peek"] in error_locs(r)
    r = client.patch("/api/params", content=b'{"eps_peek": NaN}',
                     headers={"content-type": "application/json"})
    assert r.status_code == 422 and "eps_peek" in str(r.json())
    r = client.patch("/api/params", json={"alpha_pek": 0.1})
    assert r.status_code == 422 and ["body", "alpha_pek"] in error_locs(r)
    assert client.get("/api/params").json()["params"]["alpha_peek"] == 0.3


def test_planner_selector_lists_and_refuses_unknown(client: TestClient) -> None:
    body = client.get("/api/planner").json()
    assert body["name"] == "fake" and isinstance(body["available"], list)
    r = client.put("/api/planner", json={"name": "no-such-planner"})
    assert r.status_code == 422 and ["body", "name"] in error_locs(r)


def test_missions_run_in_order_and_cancel(client: TestClient) -> None:
    first = client.post("/api/missions", json={"goal": {"x": 3.0, "y": 0.0}, "tolerance_m": 0.5})
    assert first.status_code == 201
    m1 = first.json()
    assert m1["status"] == "active" and m1["id"]
    m2 = client.post("/api/missions", json={"goal": {"x": 8.0, "y": 0.5}}).json()
    assert m2["status"] == "queued"
    ids = [m["id"] for m in client.get("/api/missions").json()]
    assert ids.index(m1["id"]) < ids.index(m2["id"])
    wait_for(lambda: client.get(f"/api/missions/{m1['id']}").json()["status"] == "succeeded",
             timeout_s=6.0)
    assert client.get(f"/api/missions/{m2['id']}").json()["status"] == "active"
    cancelled = client.delete(f"/api/missions/{m2['id']}").json()
    assert cancelled["status"] == "cancelled"
    assert client.get("/api/missions/nope").status_code == 404
    assert client.delete("/api/missions/nope").status_code == 404


def test_goal_after_the_episode_ended_is_409(client: TestClient, runtime: Runtime) -> None:
    runtime.demo = False
    runtime.backend.done = True  # type: ignore[attr-defined]
    runtime.backend.outcome = "collision"  # type: ignore[attr-defined]
    r = client.post("/api/missions", json={"goal": {"x": 5.0, "y": 0.0}})
    assert r.status_code == 409 and "collision" in r.json()["detail"]
    assert client.post("/api/sim/reset", json={}).status_code == 200
    assert client.post("/api/missions", json={"goal": {"x": 5.0, "y": 0.0}}).status_code == 201


def test_goal_outside_hallway_or_in_wall_is_422(client: TestClient) -> None:
    r = client.post("/api/missions", json={"goal": {"x": 50.0, "y": 0.0}})
    assert r.status_code == 422 and ["body", "goal", "x"] in error_locs(r)
    r = client.post("/api/missions", json={"goal": {"x": 5.0, "y": 9.0}})
    assert r.status_code == 422 and ["body", "goal", "y"] in error_locs(r)
    r = client.post("/api/missions", json={"goal": {"x": 5.65, "y": -0.55}})  # the pillar
    assert r.status_code == 422 and ["body", "goal"] in error_locs(r)
    assert "wall" in r.json()["detail"][0]["msg"]
    r = client.post("/api/missions", json={"goal": {"x": 5.0, "y": 0.0}, "speed": 3})
    assert r.status_code == 422 and ["body", "speed"] in error_locs(r)
    r = client.post("/api/missions", content=b'{"goal": {"x": NaN, "y": 0}}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and ["body", "goal", "x"] in error_locs(r)


def test_teleop_silence_stops_the_robot(client: TestClient, runtime: Runtime) -> None:
    """Over REST; how soon (by 0.5 s, counted in ticks) is in tests/app/runtime/test_teleop_timeout.py."""
    assert client.post("/api/mode", json={"mode": "teleop"}).json()["mode"] == "teleop"
    for _ in range(5):
        assert client.post("/api/teleop", json={"v": 0.8, "omega": 0.0}).json()["accepted"]
        time.sleep(0.05)
    wait_for(lambda: runtime.snapshot.decision is not None
             and runtime.snapshot.decision.command.v_mps > 0.5, timeout_s=5.0)
    wait_for(lambda: runtime.snapshot.decision is not None
             and runtime.snapshot.decision.command.v_mps == 0.0, timeout_s=5.0, step_s=0.005)
    assert client.get("/api/state").json()["source"] == "timeout"


def test_estop_latches_over_rest(client: TestClient, runtime: Runtime) -> None:
    wait_for(lambda: runtime.snapshot.decision is not None
             and runtime.snapshot.decision.command.v_mps > 0.0)
    assert client.post("/api/estop").json()["estop"] is True
    assert runtime.backend.sent[-1] == Command.stop()  # type: ignore[attr-defined]
    assert runtime.backend.robot.v_mps == 0.0  # type: ignore[attr-defined]
    wait_for(lambda: client.get("/api/state").json()["command"]["v"] == 0.0)
    client.post("/api/teleop", json={"v": 1.0, "omega": 0.0})
    time.sleep(0.3)
    state = client.get("/api/state").json()
    assert state["estop"] and state["command"]["v"] == 0.0 and state["source"] == "estop"
    reset = client.post("/api/estop/reset").json()
    assert reset == {"estop": False, "reason": "", "on_hold": True}
    time.sleep(0.3)
    state = client.get("/api/state").json()
    assert state["command"]["v"] == 0.0 and state["on_hold"]
    client.post("/api/mode", json={"mode": "auto"})
    wait_for(lambda: client.get("/api/state").json()["command"]["v"] > 0.0)


def test_mode_and_teleop_bad_input(client: TestClient) -> None:
    assert client.post("/api/mode", json={"mode": "fly"}).status_code == 422
    r = client.post("/api/teleop", json={"v": 1.0})
    assert r.status_code == 422 and ["body", "omega"] in error_locs(r)
    r = client.post("/api/teleop", json={"v": 1e9, "omega": 0})
    assert r.status_code == 422 and ["body", "v"] in error_locs(r)


def test_planner_exception_stops_and_shows_fault(client: TestClient, runtime: Runtime) -> None:
    runtime.planner.fail = True  # type: ignore[attr-defined]
    wait_for(lambda: any("planner error" in f for f in client.get("/api/state").json()["faults"]))
    assert client.get("/api/state").json()["command"]["v"] == 0.0
    assert runtime.running
    runtime.planner.fail = False  # type: ignore[attr-defined]
    wait_for(lambda: client.get("/api/state").json()["faults"] == [])


def test_drive_fault_stops_robot_and_is_shown(client: TestClient, runtime: Runtime) -> None:
    runtime.backend.fault = "axis 1 heartbeat lost"  # type: ignore[attr-defined]
    wait_for(lambda: client.get("/api/state").json()["source"] == "fault")
    s = client.get("/api/state").json()
    assert s["command"]["v"] == 0.0 and "axis 1 heartbeat lost" in s["faults"]
    assert client.get("/api/health").json()["status"] == "degraded"
    client.post("/api/estop/reset")
    wait_for(lambda: client.get("/api/state").json()["faults"] == [])


def test_scenarios_and_sim_reset(client: TestClient, runtime: Runtime) -> None:
    body = client.get("/api/scenarios").json()
    assert body["current"] == "fake-hallway" and isinstance(body["scenarios"], list)
    wait_for(lambda: runtime.snapshot.obs is not None and runtime.snapshot.obs.robot.x_m > 1.1)
    r = client.post("/api/sim/reset", json={"seed": 4})
    assert r.status_code == 200
    assert runtime.backend.seed == 4  # type: ignore[attr-defined]
    r = client.post("/api/sim/reset", json={"human_speed": -1})
    assert r.status_code == 422 and ["body", "human_speed"] in error_locs(r)
    r = client.post("/api/sim/reset", json={"colour": "red"})
    assert r.status_code == 422 and ["body", "colour"] in error_locs(r)


def test_state_shows_one_cost_entry_per_critic_with_contact_apart() -> None:
    from planner.critics import CRITICS
    from planner.peek_pass import PeekPassPlanner

    runtime = Runtime(fast_settings(), backend=HallwayBackend(), planner=PeekPassPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        wait_for(lambda: runtime.snapshot.plan.chosen is not None, timeout_s=20.0)
        terms = client.get("/api/state").json()["cost_terms"]
    assert list(terms) == [critic.name for critic in CRITICS]
    assert "contact" in terms and "human" in terms
