"""The dashboard's planner selector offers the three peek arms, and switching to ``blind`` sets c3 = 0."""

from __future__ import annotations

from fastapi.testclient import TestClient


def test_selector_lists_peek_nopeek_and_blind_in_registry_order(client: TestClient) -> None:
    available = client.get("/api/planner").json()["available"]
    assert [n for n in available if n in ("peek", "nopeek", "blind")] == ["peek", "nopeek", "blind"]


def test_switching_to_blind_serves_its_zero_c3(client: TestClient) -> None:
    r = client.put("/api/planner", json={"name": "blind"})
    assert r.status_code == 200 and r.json()["name"] == "blind"
    params = client.get("/api/params").json()
    assert params["planner"] == "blind" and params["params"]["c3"] == 0.0


def test_dashboard_offers_distilled_and_switching_serves_peeks_parameters(client: TestClient) -> None:
    assert "distilled" in client.get("/api/planner").json()["available"]
    r = client.put("/api/planner", json={"name": "distilled"})
    assert r.status_code == 200 and r.json()["name"] == "distilled"
    params = client.get("/api/params").json()
    assert params["planner"] == "distilled" and "alpha_peek" in params["params"] and "c3" in params["params"]
