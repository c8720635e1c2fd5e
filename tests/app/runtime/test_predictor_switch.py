"""The human predictor chosen at ``serve`` start (flag or PEEKPASS_PREDICTOR) and live over
``PATCH /api/params``; the frame and the dashboard's metrics show the one that ran."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from app.runtime.loop import Runtime
from app.settings import Settings
from app.web.main import create_app
from app.web.server import settings_from_args
from planner.peek_pass import PeekPassPlanner
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import HallwayBackend

ROOT = Path(__file__).resolve().parents[3]


def _runtime(tmp_path: Path, **settings: object) -> Runtime:
    return Runtime(fast_settings(data_dir=tmp_path, **settings), backend=HallwayBackend(human_x_m=4.0))


def test_serve_flag_and_environment_choose_the_predictor(monkeypatch: pytest.MonkeyPatch) -> None:
    assert settings_from_args(argparse.Namespace(predictor="resmix")).predictor == "resmix"
    monkeypatch.setenv("PEEKPASS_PREDICTOR", "sgan")
    assert Settings().predictor == "sgan"
    with pytest.raises(ValidationError, match="unknown predictor"):
        Settings(predictor="oracle")


def test_the_start_predictor_reaches_the_planner_and_the_frame(tmp_path: Path) -> None:
    runtime = _runtime(tmp_path, predictor="resmix", realtime=False)
    assert runtime.params()["predictor"] == "resmix"
    runtime.missions.add(15.0, 0.0, 0.5)
    last = [runtime.tick() for _ in range(4)][-1]
    assert last.obs is not None and last.obs.tracks, "the human must be seen for a prediction"
    assert last.predictor == "resmix" and json.loads(last.frame)["predictor"] == "resmix"
    default = _runtime(tmp_path / "default", realtime=False)
    assert default.params()["predictor"] == "cv"  # the default stays CVM-S


def test_predictor_switches_live_over_the_api(tmp_path: Path) -> None:
    runtime = Runtime(fast_settings(data_dir=tmp_path), backend=HallwayBackend(human_x_m=4.0), planner=PeekPassPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as client:
        schema = client.get("/api/params/schema").json()
        assert schema["json_schema"]["properties"]["predictor"]["enum"] == ["cv", "sgan", "resmix"]
        version = client.get("/api/params").json()["version"]
        out = client.patch("/api/params", json={"predictor": "resmix"})
        assert out.status_code == 200 and out.json()["params"]["predictor"] == "resmix"
        assert out.json()["version"] == version + 1
        wait_for(lambda: runtime.snapshot.predictor == "resmix", timeout_s=10.0)
        assert client.get("/api/state").json()["predictor"] == "resmix"
        bad = client.patch("/api/params", json={"predictor": "oracle"})
        assert bad.status_code == 422 and client.get("/api/params").json()["params"]["predictor"] == "resmix"
        assert client.patch("/api/params", json={"predictor": "cv"}).json()["params"]["predictor"] == "cv"
        wait_for(lambda: runtime.snapshot.predictor == "cv", timeout_s=10.0)


def test_dashboard_offers_the_predictor_from_the_parameter_schema() -> None:
    html = (ROOT / "static" / "index.html").read_text()
    js = (ROOT / "static" / "app.js").read_text()
    assert 'id="predictor-select" data-param="predictor"' in html
    assert "properties || {}).predictor" in js  # choices read from the served schema, not written in the page
    assert '{ predictor: $("predictor-select").value }' in js
