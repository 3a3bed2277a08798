"""API keys and roles: scada posts cards, viewer reads, operator also trains/inverts/simulates,
admin also writes wells."""

import json
import socket
import subprocess
import sys

import httpx
import pytest
from pydantic import ValidationError

from service import deps
from service.settings import Settings

from .conftest import ROOT, WELL_01, ApiProcess, child_env

KEYS = {"scada": "k-scada-test", "viewer": "k-viewer-test", "operator": "k-operator-test", "admin": "k-admin-test"}


@pytest.fixture(scope="module")
def secured(redis_server, tmp_path_factory):
    logs = tmp_path_factory.mktemp("auth")
    app = ApiProcess(redis_server.url, logs / "api.log", logs / "models",
                     API_KEYS=",".join(f"{key}:{role}" for role, key in KEYS.items()))
    yield app
    app.stop()


def call(app, method, path, role=None, bearer=False, **kwargs):
    headers = {}
    if role is not None:
        key = KEYS.get(role, role)
        headers = {"Authorization": f"Bearer {key}"} if bearer else {"X-API-Key": key}
    return httpx.request(method, app.url + path, headers=headers, timeout=20, **kwargs)


def test_missing_and_unknown_keys_are_401(secured):
    for role in (None, "not-a-key"):
        r = call(secured, "GET", "/v1/wells", role)
        assert r.status_code == 401
        assert r.json()["error"]["code"] == "unauthenticated"


def test_an_empty_key_header_beside_a_bearer_key_is_no_key(secured):
    """A client that sends an empty X-API-Key when none is configured, and its key as a Bearer
    token: the Bearer key counts."""
    headers = {"X-API-Key": "", "Authorization": f"Bearer {KEYS['operator']}"}
    assert httpx.get(secured.url + "/v1/wells", headers=headers, timeout=20).status_code == 200
    assert httpx.get(secured.url + "/v1/wells", headers={"X-API-Key": ""}, timeout=20).status_code == 401


def test_roles(secured):
    well = json.loads(WELL_01)
    assert call(secured, "PUT", "/v1/wells/auth-w", "operator", json=well).status_code == 403
    assert call(secured, "PUT", "/v1/wells/auth-w", "scada", json=well).status_code == 403
    assert call(secured, "PUT", "/v1/wells/auth-w", "admin", json=well).status_code in (200, 201)
    assert call(secured, "GET", "/v1/wells/auth-w", "operator").status_code == 200
    assert call(secured, "GET", "/v1/wells/auth-w", "admin", bearer=True).status_code == 200
    r = call(secured, "GET", "/v1/wells/auth-w", "scada")
    assert r.status_code == 403 and "scada" in r.json()["error"]["message"]
    assert call(secured, "POST", "/v1/wells/auth-w/simulations", "scada", json={}).status_code == 403
    assert call(secured, "POST", "/v1/wells/auth-w/simulations", "operator",
                json={"conditions": ["normal"]}).status_code == 202


def test_health_and_metrics_need_no_key(secured):
    assert call(secured, "GET", "/healthz").status_code == 200
    assert call(secured, "GET", "/readyz").status_code == 200
    assert call(secured, "GET", "/metrics").status_code == 200


def test_open_mode_is_announced_loudly(api, secured):
    assert "NO API KEYS CONFIGURED" in api.log.read_text()
    assert "NO API KEYS CONFIGURED" not in secured.log.read_text()


def test_the_card_intake_needs_a_key_before_anything_else(secured):
    card = {"position": [0.0, 1.0] * 30, "load": [1.0, 2.0] * 30}
    for path in ("/v1/wells/no-such-well/cards", "/v1/wells/bad id!/cards", "/v1/diagnose"):
        assert call(secured, "POST", path, json=card).status_code == 401
    assert call(secured, "POST", "/v1/cards:batch", json={"cards": []}).status_code == 401
    assert call(secured, "POST", "/v1/wells/no-such-well/cards", "scada", json=card).status_code == 404
    assert call(secured, "POST", "/v1/wells/bad id!/cards", "scada", json=card).status_code == 422
    assert call(secured, "POST", "/v1/wells/no-such-well/cards", "operator", bearer=True, json=card).status_code == 404


def test_the_viewer_role_reads_and_does_nothing_else(secured):
    well = json.loads(WELL_01)
    assert call(secured, "PUT", "/v1/wells/view-w", "admin", json=well).status_code in (200, 201)
    for path in ("/v1/wells", "/v1/wells/view-w", "/v1/wells/view-w/cards", "/v1/wells/view-w/models"):
        assert call(secured, "GET", path, "viewer").status_code == 200, path
    assert call(secured, "GET", "/v1/jobs/no-such-job", "viewer").status_code == 404
    card = {"position": [0.0, 1.0] * 30, "load": [1.0, 2.0] * 30}
    for method, path, body in (("PUT", "/v1/wells/view-w", well), ("POST", "/v1/wells/view-w/models", {}),
                               ("POST", "/v1/wells/view-w/simulations", {"conditions": ["normal"]}),
                               ("POST", "/v1/wells/view-w/cards/c1/production", None),
                               ("POST", "/v1/wells/view-w/models/v0001/activate", None),
                               ("POST", "/v1/wells/view-w/cards", card), ("POST", "/v1/diagnose", card),
                               ("POST", "/v1/cards:batch", {"cards": [{"well_id": "view-w", **card}]})):
        r = call(secured, method, path, "viewer", json=body)
        assert r.status_code == 403 and r.json()["error"]["code"] == "forbidden", (method, path, r.text)


def test_keys_are_compared_in_constant_time_with_every_key(monkeypatch):
    compared = []

    def compare_digest(a, b):
        compared.append((a, b))
        return a == b

    monkeypatch.setattr(deps.hmac, "compare_digest", compare_digest)
    roles = {"k-one": "scada", "k-two": "admin", "k-three": "viewer"}
    assert deps.role_of("k-two", roles) == "admin"
    assert len(compared) == 3  # no early exit at the match, no dictionary lookup by the key itself
    compared.clear()
    assert deps.role_of("k-tw", roles) is None and len(compared) == 3
    assert deps.role_of("k-\u00e9", roles) is None  # a non-ASCII header value is no error


def test_the_example_keys_are_refused_unless_local_development():
    example = "change-me-scada:scada,change-me-admin:admin"
    with pytest.raises(ValidationError, match="example keys"):
        Settings(api_keys=example, local_development=False)
    assert Settings(api_keys=example, local_development=True).key_roles["change-me-admin"] == "admin"
    assert Settings(api_keys="a-real-key:scada", local_development=False).key_roles == {"a-real-key": "scada"}
    # the API itself does not start with them
    started = subprocess.run([sys.executable, "-c", "import service.asgi"], cwd=ROOT, capture_output=True, text=True,
                             env=child_env("redis://127.0.0.1:1/0", API_KEYS=example, LOCAL_DEVELOPMENT="false"),
                             timeout=60)
    assert started.returncode != 0 and "example keys" in started.stderr


def test_metrics_can_require_a_key(redis_server, tmp_path):
    app = ApiProcess(redis_server.url, tmp_path / "api.log", tmp_path / "models", METRICS_REQUIRE_KEY="true",
                     API_KEYS=",".join(f"{key}:{role}" for role, key in KEYS.items()))
    try:
        assert call(app, "GET", "/metrics").status_code == 401
        assert call(app, "GET", "/metrics", "scada").status_code == 403
        for role in ("viewer", "operator", "admin"):
            r = call(app, "GET", "/metrics", role, bearer=True)
            assert r.status_code == 200 and "rodpump_http_requests" in r.text
        assert call(app, "GET", "/healthz").status_code == 200  # the probes stay open
    finally:
        app.stop()


def test_quantify_on_the_intake_needs_the_operator_role(secured):
    """``?quantify=true`` queues slow work, as POST .../production does: a scada key is refused
    before its card is read, diagnosed or stored."""
    from rodpump.wells import well_from_dict

    from .conftest import measured_cards

    assert call(secured, "PUT", "/v1/wells/auth-q", "admin", json=json.loads(WELL_01)).status_code in (200, 201)
    card = {**measured_cards(well_from_dict(json.loads(WELL_01)), ["normal"])[0], "card_id": "q-1"}
    refused = call(secured, "POST", "/v1/wells/auth-q/cards", "scada", params={"quantify": "true"}, json=card)
    assert refused.status_code == 403 and refused.json()["error"]["code"] == "forbidden"
    assert call(secured, "GET", "/v1/wells/auth-q/cards/q-1", "operator").status_code == 404
    assert call(secured, "POST", "/v1/wells/auth-q/cards", "scada", json=card).status_code == 200
    accepted = call(secured, "POST", "/v1/wells/auth-q/cards", "operator", params={"quantify": "true"}, json=card)
    assert accepted.status_code in (200, 422), accepted.text  # 422: a condition the inversion does not cover
    assert accepted.status_code == 200 or accepted.json()["error"]["code"] == "not_invertible"


def test_deletes_need_the_operator_or_admin_role(secured):
    well = json.loads(WELL_01)
    for well_id in ("auth-del-1", "auth-del-2"):
        assert call(secured, "PUT", f"/v1/wells/{well_id}", "admin", json=well).status_code in (200, 201)
    for role in ("scada", "viewer"):
        assert call(secured, "DELETE", "/v1/wells/auth-del-1", role).status_code == 403
        assert call(secured, "DELETE", "/v1/wells/auth-del-1/cards/c-1", role).status_code == 403
    assert call(secured, "DELETE", "/v1/wells/auth-del-1").status_code == 401
    assert call(secured, "DELETE", "/v1/wells/auth-del-1/cards/c-1", "operator").status_code == 404  # no such card
    assert call(secured, "DELETE", "/v1/wells/auth-del-1", "operator").status_code == 204
    assert call(secured, "DELETE", "/v1/wells/auth-del-2", "admin").status_code == 204


def test_the_key_is_checked_before_the_body_is_read(secured):
    """An unauthenticated request was answered 422 for its body (FastAPI read and parsed it
    first), and a large one cost its parsing before it was refused."""
    for method, path in (("POST", "/v1/wells/auth-w/simulations"), ("PUT", "/v1/wells/auth-w"),
                         ("POST", "/v1/wells/auth-w/cards"), ("POST", "/v1/cards:batch"), ("POST", "/v1/diagnose")):
        for role in (None, "not-a-key"):
            r = call(secured, method, path, role, content=b'{"not json')
            assert r.status_code == 401, (method, path, r.text)
            assert r.json()["error"]["code"] == "unauthenticated" and r.headers["www-authenticate"] == "ApiKey"
    # a large body is not read at all: the answer comes while the client is still sending it
    with socket.create_connection(("127.0.0.1", int(secured.url.rsplit(":", 1)[1]))) as sock:
        sock.sendall(b"POST /v1/wells/auth-w/cards HTTP/1.1\r\nHost: t\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 3300000\r\n\r\n{\"position\": [")
        sock.settimeout(5)
        assert sock.recv(4096).startswith(b"HTTP/1.1 401")
    assert call(secured, "GET", "/openapi.json").status_code == 200  # the documents stay open
    assert call(secured, "GET", "/docs").status_code == 200
