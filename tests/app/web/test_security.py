"""Access control: bind check, token on mutating routes and WebSockets, Origin, Host, docs."""

from __future__ import annotations

import json
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.cli import main as cli_main
from app.runtime.loop import Runtime
from app.web.main import create_app
from app.web.security import (
    InsecureBindError,
    check_bind,
    docs_enabled,
    is_loopback,
    token_weakness,
)
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend

TOKEN = "correct-horse-battery-staple-42"
LOCAL = ("127.0.0.1", 50000)
REMOTE = ("192.0.2.7", 50000)


def make_runtime(tmp_path: Path, **overrides: Any) -> Runtime:
    settings = fast_settings(data_dir=tmp_path, **overrides)
    return Runtime(settings, backend=HallwayBackend(), planner=GoalPlanner())


@pytest.fixture
def guarded(tmp_path: Path) -> Iterator[tuple[TestClient, Runtime]]:
    runtime = make_runtime(tmp_path, token=TOKEN)
    with TestClient(create_app(runtime.settings, runtime=runtime), client=LOCAL) as client:
        wait_for(lambda: runtime.snapshot.seq >= 2)
        yield client, runtime


def detail_loc(response: Any) -> list[str]:
    body = response.json()
    return list(body["detail"][0]["loc"])


# -- binding ----------------------------------------------------------------------


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "::1", "127.0.0.2", "[::1]"])
def test_loopback_binds_need_no_token(host: str) -> None:
    assert is_loopback(host)
    check_bind(host, None, viser_host="127.0.0.1")


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.20", "robot.local"])
def test_other_binds_refuse_without_a_token_and_say_why(host: str) -> None:
    assert not is_loopback(host)
    with pytest.raises(InsecureBindError, match="PEEKPASS_TOKEN"):
        check_bind(host, None)
    with pytest.raises(InsecureBindError, match="shorter"):
        check_bind(host, "short")
    check_bind(host, TOKEN)


def test_viser_never_binds_beyond_loopback() -> None:
    with pytest.raises(InsecureBindError, match="viser"):
        check_bind("0.0.0.0", TOKEN, viser_host="0.0.0.0")


def test_serve_on_all_interfaces_without_token_exits_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.delenv("PEEKPASS_TOKEN", raising=False)
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path))
    assert cli_main(["serve", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "refusing to listen on 0.0.0.0" in err and "PEEKPASS_TOKEN" in err


@pytest.mark.parametrize(("token", "reason"), [
    (" " * 16, "spaces"),
    ("a" * 16, "distinct"),
    ("ab" * 8, "distinct"),
    ("abcd" * 4, "distinct"),
    ("abcdefgh" + "a" * 8, "entropy"),
    ("\tpeekpass-token-42", "spaces"),
])
def test_tokens_without_entropy_are_refused_on_any_bind(token: str, reason: str) -> None:
    assert token_weakness(token) is not None
    for host in ("127.0.0.1", "0.0.0.0"):
        with pytest.raises(InsecureBindError, match=f"too weak: .*{reason}"):
            check_bind(host, token)


def test_random_tokens_pass_the_entropy_rule() -> None:
    assert token_weakness(TOKEN) is None
    for _ in range(200):
        assert token_weakness(secrets.token_urlsafe(12)) is None
        assert token_weakness(secrets.token_urlsafe(24)) is None


def test_a_weak_token_stops_serve_and_create_app(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.setenv("PEEKPASS_TOKEN", "x" * 16)
    monkeypatch.setenv("PEEKPASS_DATA_DIR", str(tmp_path))
    assert cli_main(["serve", "--port", "0"]) == 2
    assert "PEEKPASS_TOKEN is too weak" in capsys.readouterr().err
    with pytest.raises(InsecureBindError, match="too weak"):
        create_app(fast_settings(data_dir=tmp_path, token=" " * 16))


# -- REST -------------------------------------------------------------------------


def test_mutating_routes_need_the_token(guarded: tuple[TestClient, Runtime]) -> None:
    client, runtime = guarded
    for method, path, body in [
        ("POST", "/api/estop", None),
        ("POST", "/api/teleop", {"v": 0.5, "omega": 0.0}),
        ("PATCH", "/api/params", {"alpha_peek": 0.5}),
        ("POST", "/api/missions", {"goal": {"x": 5.0, "y": 0.0}}),
        ("POST", "/api/mode", {"mode": "teleop"}),
    ]:
        response = client.request(method, path, json=body)
        assert response.status_code == 401, path
        assert detail_loc(response) == ["header", "authorization"]
        assert response.headers["www-authenticate"].startswith("Bearer")
    assert not runtime.governor.estopped
    assert runtime.params()["alpha_peek"] == pytest.approx(0.3)
    assert runtime.governor.mode == "auto"


def test_bearer_or_peekpass_header_is_accepted(guarded: tuple[TestClient, Runtime]) -> None:
    client, runtime = guarded
    wrong = client.post("/api/estop", headers={"Authorization": "Bearer not-the-token"})
    assert wrong.status_code == 401 and "wrong" in wrong.json()["detail"][0]["msg"]
    assert not runtime.governor.estopped
    ok = client.patch("/api/params", json={"alpha_peek": 0.5},
                      headers={"X-Peekpass-Token": TOKEN})
    assert ok.status_code == 200
    assert client.post("/api/estop", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    assert runtime.governor.estopped


def test_reads_stay_open_on_loopback_only(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path, token=TOKEN)
    app = create_app(runtime.settings, runtime=runtime)
    with TestClient(app, client=LOCAL) as local:
        assert local.get("/api/state").status_code == 200
        remote = TestClient(app, client=REMOTE)  # same app, already started: no second lifespan
        assert remote.get("/api/state").status_code == 401
        assert remote.get("/api/runs").status_code == 401
        authed = remote.get("/api/state", headers={"Authorization": f"Bearer {TOKEN}"})
        assert authed.status_code == 200
        assert remote.get("/").status_code == 200  # the page itself holds nothing secret
        remote.get(f"/?token={TOKEN}")  # a remote browser signs in: its polls carry the cookie
        assert remote.get("/api/state").status_code == 200
        assert remote.post("/api/estop").status_code == 401  # but no change without an Origin
        assert remote.post("/api/estop", headers={"Origin": "http://testserver"}).status_code == 200


def test_cross_site_requests_are_refused_even_without_a_token(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime), client=LOCAL) as client:
        evil = client.post("/api/estop/reset", headers={"Origin": "http://evil.example"})
        assert evil.status_code == 403 and detail_loc(evil) == ["header", "origin"]
        same = client.post("/api/estop", headers={"Origin": "http://testserver"})
        assert same.status_code == 200


def test_dns_rebinding_host_is_refused_without_a_token(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path)
    with TestClient(create_app(runtime.settings, runtime=runtime), client=LOCAL) as client:
        response = client.get("/api/state", headers={"Host": "attacker.example:8000"})
        assert response.status_code == 421 and detail_loc(response) == ["header", "host"]
        assert client.get("/api/state", headers={"Host": "127.0.0.1:8000"}).status_code == 200


@pytest.mark.parametrize("path", ["/api/state", "/api/runs", "/api/params", "/openapi.json", "/docs", "/"])
def test_dns_rebinding_host_is_refused_with_a_token_too(
    guarded: tuple[TestClient, Runtime], path: str
) -> None:
    client, _ = guarded
    evil = {"Host": "evil.com"}
    response = client.get(path, headers=evil)
    assert response.status_code == 421 and detail_loc(response) == ["header", "host"]
    assert client.get(path, headers={"Host": "evil.com:8000", "Cookie": "peekpass_token=nope"}) \
        .status_code == 421
    # a client that holds the token may use any name for the server
    assert client.get(path, headers={**evil, "Authorization": f"Bearer {TOKEN}"}).status_code == 200
    # loopback names and plain IP addresses (which DNS rebinding cannot produce) are served
    for host in ("127.0.0.1:8000", "localhost", "192.168.1.20:8000", "[::1]:8000"):
        assert client.get(path, headers={"Host": host}).status_code == 200, host


def test_dns_rebinding_cannot_open_the_stream_with_a_token_set(
    guarded: tuple[TestClient, Runtime],
) -> None:
    client, _ = guarded
    assert ws_refused(client, "/ws/stream", {"Host": "evil.com"}) == 1008
    with client.websocket_connect(f"/ws/stream?token={TOKEN}", headers={"Host": "evil.com"}) as ws:
        assert json.loads(ws.receive_text())["type"] in ("grid", "frame")


def test_browser_signs_in_with_the_token_query_once(guarded: tuple[TestClient, Runtime]) -> None:
    client, runtime = guarded
    page = client.get(f"/?token={TOKEN}")
    assert page.status_code == 200
    cookie = page.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    assert "set-cookie" not in client.get("/?token=wrong").headers
    same_origin = {"Origin": "http://testserver"}
    assert client.post("/api/estop", headers=same_origin).status_code == 200
    assert runtime.governor.estopped
    client.cookies.clear()
    assert client.post("/api/estop/reset", headers=same_origin).status_code == 401


# -- WebSockets ---------------------------------------------------------------------


def ws_refused(client: TestClient, url: str, headers: dict[str, str] | None = None) -> int:
    with pytest.raises(WebSocketDisconnect) as info:
        with client.websocket_connect(url, headers=headers or {}) as ws:
            ws.receive_text()
    return info.value.code


def test_stream_needs_the_token_as_query_or_cookie(guarded: tuple[TestClient, Runtime]) -> None:
    client, _ = guarded
    assert ws_refused(client, "/ws/stream") == 1008
    assert ws_refused(client, "/ws/stream?token=nope") == 1008
    with client.websocket_connect(f"/ws/stream?token={TOKEN}") as ws:
        assert json.loads(ws.receive_text())["type"] in ("grid", "frame")
    client.cookies.set("peekpass_token", TOKEN)
    with client.websocket_connect("/ws/stream") as ws:
        assert json.loads(ws.receive_text())["type"] in ("grid", "frame")


def test_stream_checks_origin(guarded: tuple[TestClient, Runtime]) -> None:
    client, _ = guarded
    url = f"/ws/stream?token={TOKEN}"
    assert ws_refused(client, url, {"Origin": "http://evil.example"}) == 1008
    with client.websocket_connect(url, headers={"Origin": "http://testserver"}) as ws:
        ws.receive_text()


def test_allowed_origins_extend_the_same_origin_rule(tmp_path: Path) -> None:
    runtime = make_runtime(tmp_path, allowed_origins=["http://console.lab:9000"])
    with TestClient(create_app(runtime.settings, runtime=runtime), client=LOCAL) as client:
        with client.websocket_connect("/ws/stream", headers={"Origin": "http://console.lab:9000"}) as ws:
            ws.receive_text()
        assert ws_refused(client, "/ws/stream", {"Origin": "http://console.lab:9001"}) == 1008


# -- docs -----------------------------------------------------------------------------


def test_docs_only_on_loopback_unless_asked(tmp_path: Path) -> None:
    assert docs_enabled("127.0.0.1", None) and not docs_enabled("0.0.0.0", None)
    assert docs_enabled("0.0.0.0", True) and not docs_enabled("127.0.0.1", False)
    for host, docs, expected in [("0.0.0.0", None, 404), ("0.0.0.0", True, 200)]:
        runtime = make_runtime(tmp_path, token=TOKEN, host=host, docs=docs)
        with TestClient(create_app(runtime.settings, runtime=runtime), client=LOCAL) as client:
            assert client.get("/docs").status_code == expected
            assert client.get("/openapi.json").status_code == expected


def test_every_mutating_operation_of_the_schema_needs_the_token(
    guarded: tuple[TestClient, Runtime],
) -> None:
    client, runtime = guarded
    schema = client.get("/openapi.json").json()
    mutating = [(method.upper(), path) for path, ops in schema["paths"].items()
                for method in ops if method.upper() not in ("GET", "HEAD", "OPTIONS")]
    assert len(mutating) >= 8
    for method, path in mutating:
        url = path.replace("{mission_id}", "m1").replace("{run_id}", "x")
        response = client.request(method, url, json={})
        assert response.status_code == 401, (method, path, response.text)
        assert detail_loc(response) == ["header", "authorization"]
    assert not runtime.governor.estopped and runtime.governor.mode == "auto"
