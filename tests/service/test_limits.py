"""Slow and oversized clients and work floods (issue 13, item 16), against real processes."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import socket
import subprocess
import time

import httpx
import pytest
from redis import Redis

from service.services import readiness
from service.settings import Settings

from .conftest import WELL_01, ApiProcess, WorkerProcess, poll_job


@contextlib.contextmanager
def tmpfs(path, options: str):
    """A tmpfs mounted at ``path`` (the tests run as root, as CI does); skipped where mounting is
    not allowed."""
    path.mkdir(parents=True, exist_ok=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def test_readyz_fails_on_a_read_only_model_store(redis_server, tmp_path):
    with tmpfs(tmp_path / "models", "ro,size=1m") as models:
        api = ApiProcess(redis_server.url, tmp_path / "api.log", models)
        try:
            import httpx  # noqa: PLC0415

            ready = httpx.get(api.url + "/readyz", timeout=10)
            assert ready.status_code == 503
            assert ready.json()["checks"]["model_store"].startswith("not writable: Read-only file system")
            assert ready.json()["checks"]["redis"] == "ok"
        finally:
            api.stop()


def test_readiness_fails_on_a_full_model_store(redis_server, tmp_path):
    """A full disk still makes an empty file (what the probe wrote before): the probe writes
    data and syncs it."""
    with tmpfs(tmp_path / "models", "size=64k") as models:
        filler = os.open(models / "filler", os.O_WRONLY | os.O_CREAT)
        with contextlib.suppress(OSError):
            while True:
                os.write(filler, b"x" * 4096)
        os.close(filler)
        checks = readiness(redis_server.client(), Settings(_env_file=None, model_dir=models))
        assert checks["model_store"] == "not writable: No space left on device"
        assert not [p for p in os.listdir(models) if p.startswith(".ready-")]  # the probe cleans up
        os.unlink(models / "filler")
        assert readiness(redis_server.client(), Settings(_env_file=None, model_dir=models))["model_store"] == "ok"


def db_url(redis_server, db: int) -> str:
    """The session's Redis, another database: queues no other test's worker takes jobs from."""
    return redis_server.url.rsplit("/", 1)[0] + f"/{db}"


def test_job_errors_show_no_absolute_paths(redis_server, tmp_path):
    """A training whose worker cannot write the model store fails with the OSError's message,
    which named the store's absolute path; now relative to the store."""
    url = db_url(redis_server, 9)
    with tmpfs(tmp_path / "models", "ro,size=1m") as models:
        api = ApiProcess(url, tmp_path / "api.log", tmp_path / "api-models")
        worker = WorkerProcess(url, tmp_path / "worker.log", MODEL_DIR=str(models))
        try:
            with httpx.Client(base_url=api.url, timeout=30) as http:
                assert http.put("/v1/wells/ro-w", json=json.loads(WELL_01)).status_code == 201
                job_id = http.post("/v1/wells/ro-w/models", json={"per_condition": 8, "calibrate": False}).json()["job_id"]
                job = poll_job(http, job_id, timeout=180)
            assert job["status"] == "failed"
            error = job["error"]
            assert error["type"] == "OSError" and "Read-only file system" in error["message"], error
            assert str(tmp_path) not in error["message"] and "/" not in error["message"].split(":", 1)[1], error
        finally:
            worker.stop()
            api.stop()
            redis = redis_server.client()
            redis.execute_command("SELECT", 9)
            redis.flushdb()


def test_a_client_gone_mid_body_is_one_log_line(redis_server, tmp_path):
    api = ApiProcess(redis_server.url, tmp_path / "api.log", tmp_path / "models")
    try:
        requests = [
            (b"POST /v1/wells/gone/cards", b"Content-Length: 100000"),
            (b"POST /v1/cards:batch", b"Content-Length: 100000"),
            (b"POST /v1/diagnose", b"Content-Length: 100000"),
            (b"POST /v1/wells/gone/cards", b"Transfer-Encoding: chunked"),
        ]
        for line, length in requests:
            with socket.create_connection(("127.0.0.1", api.port)) as sock:
                body = b'5\r\n{"pos\r\n' if b"chunked" in length else b'{"position": [1, 2, 3'
                sock.sendall(line + b" HTTP/1.1\r\nHost: t\r\nContent-Type: application/json\r\n" + length + b"\r\n\r\n"
                             + body)
                time.sleep(0.3)
        assert httpx.get(api.url + "/healthz", timeout=5).status_code == 200
        time.sleep(0.5)
    finally:
        api.stop()
    log = (tmp_path / "api.log").read_text()
    assert "Traceback" not in log and "Exception in ASGI application" not in log, log
    assert log.count("disconnected before sending all of the body") == len(requests), log


def test_queues_are_bounded_and_a_repeated_simulation_is_the_queued_job(redis_server, tmp_path):
    """No worker takes these jobs (a Redis database of its own): they stay queued."""
    url = db_url(redis_server, 10)
    api = ApiProcess(url, tmp_path / "api.log", tmp_path / "models", MAX_QUEUED_JOBS="3", QUEUE_FULL_RETRY_AFTER_S="7")
    try:
        with httpx.Client(base_url=api.url, timeout=30) as http:
            for well_id in ("q-1", "q-2"):
                assert http.put(f"/v1/wells/{well_id}", json=json.loads(WELL_01)).status_code == 201
            asked = {"conditions": ["normal"], "cards_per_condition": 2, "seed": 1}
            first = http.post("/v1/wells/q-1/simulations", json=asked)
            assert first.status_code == 202
            for _ in range(3):  # the same request again: the job already queued
                again = http.post("/v1/wells/q-1/simulations", json=asked)
                assert again.status_code == 202 and again.json()["job_id"] == first.json()["job_id"]
            other_well = http.post("/v1/wells/q-2/simulations", json=asked)  # another well: another job
            assert other_well.json()["job_id"] != first.json()["job_id"]
            assert http.post("/v1/wells/q-1/simulations", json={**asked, "seed": 2}).status_code == 202
            full = http.post("/v1/wells/q-1/simulations", json={**asked, "seed": 3})
            assert full.status_code == 503 and full.headers["retry-after"] == "7"
            assert full.json()["error"]["code"] == "queue_full"
            # the request refused holds no lock: asked again once there is room, it is queued
            redis = Redis.from_url(url)
            redis.delete("rq:queue:simulate")  # (the queue emptied by workers)
            assert http.post("/v1/wells/q-1/simulations", json={**asked, "seed": 3}).status_code == 202
            # trainings: one a well anyway; a full train queue refuses the next well's
            trainings = [http.post(f"/v1/wells/{w}/models", json={"per_condition": 8}) for w in ("q-1", "q-2")]
            assert [t.status_code for t in trainings] == [202, 202]
            for well_id in ("q-3", "q-4"):
                assert http.put(f"/v1/wells/{well_id}", json=json.loads(WELL_01)).status_code == 201
            assert http.post("/v1/wells/q-3/models", json={"per_condition": 8}).status_code == 202
            refused = http.post("/v1/wells/q-4/models", json={"per_condition": 8})
            assert refused.status_code == 503 and refused.json()["error"]["code"] == "queue_full"
            assert redis.get("rodpump:training:q-4") is None
    finally:
        api.stop()
        Redis.from_url(url).flushdb()


# --- slow and oversized clients: the API as rodpump serve starts it (`rodpump api`, uvicorn) ---

HEADER_BYTES, BODY_TIMEOUT_S, KEEP_ALIVE_S, HEADER_TIMEOUT_S = 4096, 1.0, 1, 1.5
SLACK_S = 2.0  # [s] beyond a bound, for a shared machine's scheduling


@pytest.fixture(scope="module")
def bounded_api(redis_server, tmp_path_factory):
    """An API with small bounds on slow and oversized clients, and a key."""
    logs = tmp_path_factory.mktemp("bounded")
    api = ApiProcess(redis_server.url, logs / "api.log", logs / "models", API_KEYS="k-bounded:scada",
                     MAX_HEADER_BYTES=str(HEADER_BYTES), BODY_TIMEOUT_S=str(BODY_TIMEOUT_S),
                     KEEP_ALIVE_TIMEOUT_S=str(KEEP_ALIVE_S), HEADER_TIMEOUT_S=str(HEADER_TIMEOUT_S))
    yield api
    api.stop()


def read_until_closed(sock: socket.socket, timeout: float) -> tuple[bytes, float]:
    """What the server sends until it closes the connection, and how long that took [s]
    (``timeout`` [s] at most: an AssertionError if it is still open then)."""
    started, received = time.monotonic(), b""
    while True:
        left = timeout - (time.monotonic() - started)
        assert left > 0, f"still open after {timeout} s; received {received[:200]!r}"
        sock.settimeout(left)
        try:
            chunk = sock.recv(65536)
        except ConnectionResetError:
            chunk = b""
        except TimeoutError:
            continue
        if not chunk:
            return received, time.monotonic() - started
        received += chunk


def status_of(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1]) if answer.startswith(b"HTTP/1.1 ") else 0


def test_an_idle_keep_alive_connection_is_closed(bounded_api):
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: t\r\n\r\n")
        answer, took = read_until_closed(sock, KEEP_ALIVE_S + SLACK_S)
    assert status_of(answer) == 200
    assert took >= KEEP_ALIVE_S * 0.9, took  # kept alive that long, not closed at once


def test_a_trickled_body_gets_408_within_the_bound(bounded_api):
    head = (b"POST /v1/diagnose HTTP/1.1\r\nHost: t\r\nX-API-Key: k-bounded\r\nContent-Type: application/json\r\n"
            b"Content-Length: 100000\r\n\r\n")
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        sock.sendall(head)
        started = time.monotonic()
        answer = b""
        sock.settimeout(0.2)
        while time.monotonic() - started < BODY_TIMEOUT_S + SLACK_S and not answer:
            try:
                sock.sendall(b'{"position": [1, ')  # a few bytes at a time, never the whole body
                answer = sock.recv(65536)
            except TimeoutError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                break
        rest, _ = read_until_closed(sock, SLACK_S)  # and the connection is closed
    took = time.monotonic() - started
    answer += rest
    assert status_of(answer) == 408, answer[:300]
    assert json.loads(answer.split(b"\r\n\r\n", 1)[1])["error"]["code"] == "body_timeout"
    assert BODY_TIMEOUT_S * 0.9 <= took <= BODY_TIMEOUT_S + 2 * SLACK_S, took


def test_a_trickled_body_without_a_key_is_401_before_the_body(bounded_api):
    """The key is checked from the headers: nothing waits for the body."""
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        sock.sendall(b"POST /v1/diagnose HTTP/1.1\r\nHost: t\r\nContent-Length: 100000\r\n\r\n{")
        answer, took = read_until_closed(sock, SLACK_S)
    assert status_of(answer) == 401 and took < BODY_TIMEOUT_S, (answer[:200], took)


@pytest.fixture(scope="module")
def httptools_api(redis_server, tmp_path_factory):
    logs = tmp_path_factory.mktemp("httptools")
    api = ApiProcess(redis_server.url, logs / "api.log", logs / "models", API_KEYS="k-bounded:scada",
                     MAX_HEADER_BYTES=str(HEADER_BYTES), HTTP_PARSER="httptools",
                     HEADER_TIMEOUT_S=str(HEADER_TIMEOUT_S))
    yield api
    api.stop()


@pytest.mark.parametrize("size", [HEADER_BYTES + 512, 64 * 1024, 16 * 1024 * 1024])
@pytest.mark.parametrize("parser", ["h11", "httptools"])
def test_a_header_over_the_limit_is_refused_never_answered(request, parser, size):
    """A head over MAX_HEADER_BYTES, without a key: 431 when it came whole (the app), 400 from the
    parser when it came in pieces, or the connection closed; never 200 (a 16 MiB header was).
    With h11 (the default) a head is refused before it is all read; httptools reads it all, then
    the app refuses it."""
    api = request.getfixturevalue("bounded_api" if parser == "h11" else "httptools_api")
    head = b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Padding: " + b"a" * size + b"\r\n\r\n"
    with socket.create_connection(("127.0.0.1", api.port)) as sock:
        try:
            for start in range(0, len(head), 64 * 1024):
                sock.sendall(head[start:start + 64 * 1024])
        except (BrokenPipeError, ConnectionResetError):
            pass  # refused before the end
        answer, _ = read_until_closed(sock, SLACK_S + 3)
    assert status_of(answer) in ((400, 431, 0) if parser == "h11" else (431,)), answer[:300]
    if parser == "h11" and size >= 64 * 1024:  # in pieces: the parser's
        assert status_of(answer) in (400, 0), answer[:300]
    if status_of(answer) == 431:
        assert json.loads(answer.split(b"\r\n\r\n", 1)[1])["error"]["code"] == "header_too_large"


def test_a_header_within_the_limit_is_served(bounded_api):
    ok = httpx.get(bounded_api.url + "/healthz", headers={"X-Padding": "a" * (HEADER_BYTES // 2)}, timeout=10)
    assert ok.status_code == 200


def test_a_trickled_header_is_closed_once_it_passes_the_size_bound(bounded_api):
    """A head trickled fast enough to beat HEADER_TIMEOUT_S is still refused once past
    MAX_HEADER_BYTES."""
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Padding: ")
        started, answer = time.monotonic(), b""
        sock.settimeout(0.01)
        while not answer and time.monotonic() - started < 30:
            try:
                sock.sendall(b"a" * 200)
                answer = sock.recv(65536)
            except TimeoutError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                break
        rest, _ = read_until_closed(sock, SLACK_S)
    assert status_of(answer + rest) == 400, (answer + rest)[:300]


def trickle_until_closed(sock: socket.socket, data: bytes, every_s: float, timeout: float) -> tuple[bytes, float]:
    """Send ``data`` a byte every ``every_s`` [s] until the server closes the connection (an
    AssertionError if it is still open after ``timeout`` [s]); what it sent, and when it closed."""
    started, received = time.monotonic(), b""
    sock.settimeout(every_s)
    for i in itertools.count():
        assert time.monotonic() - started < timeout, f"still open after {timeout} s"
        try:
            sock.sendall(data[i % len(data):i % len(data) + 1])
            chunk = sock.recv(65536)
        except TimeoutError:
            continue
        except (BrokenPipeError, ConnectionResetError):
            break
        if not chunk:
            break
        received += chunk
    return received, time.monotonic() - started


@pytest.mark.parametrize("parser", ["h11", "httptools"])
def test_a_trickled_header_is_closed_at_the_header_timeout(request, parser):
    """A head arriving a byte at a time, never complete, is closed HEADER_TIMEOUT_S after the
    connection opened, unanswered: uvicorn alone held it for good (a byte cancels its keep-alive)."""
    api = request.getfixturevalue("bounded_api" if parser == "h11" else "httptools_api")
    with socket.create_connection(("127.0.0.1", api.port)) as sock:
        answer, took = trickle_until_closed(sock, b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Slow: aaaa",
                                            0.1, HEADER_TIMEOUT_S + SLACK_S)
    assert answer == b"" and HEADER_TIMEOUT_S * 0.9 <= took, (answer[:200], took)


def test_a_silent_connection_is_closed_at_the_header_timeout(bounded_api):
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        answer, took = read_until_closed(sock, HEADER_TIMEOUT_S + SLACK_S)
    assert answer == b"" and took >= HEADER_TIMEOUT_S * 0.9, took


def test_a_kept_alive_connection_owes_each_head_in_time(bounded_api):
    """Requests with bodies (by length and chunked) on one connection are served, their bodies
    not taken for heads; then a later head trickled from its first byte is closed in time."""
    body = b'{"position": [0, 1, 2, 1], "load": [1, 2, 2, 1]}'
    requests = (b"POST /v1/diagnose HTTP/1.1\r\nHost: t\r\nX-API-Key: k-bounded\r\nContent-Type: application/json\r\n"
                b"Content-Length: %d\r\n\r\n%s" % (len(body), body),
                b"POST /v1/diagnose HTTP/1.1\r\nHost: t\r\nX-API-Key: k-bounded\r\nContent-Type: application/json\r\n"
                b"Transfer-Encoding: chunked\r\n\r\n%x;note=1\r\n%s\r\n0\r\nX-Trailer: t\r\n\r\n" % (len(body), body))
    with socket.create_connection(("127.0.0.1", bounded_api.port)) as sock:
        for wire in requests:
            for part in (wire[:20], wire[20:]):  # a head in two reads, in time
                sock.sendall(part)
                time.sleep(0.3)
            sock.settimeout(5)
            answer = sock.recv(65536)
            assert status_of(answer) == 422, answer[:300]  # a card too short: refused by the app, served
        time.sleep(KEEP_ALIVE_S / 2)  # idle between requests: the keep-alive's bound, not the head's
        answer, took = trickle_until_closed(sock, b"GET /healthz HTTP/1.1\r\n", 0.1, HEADER_TIMEOUT_S + SLACK_S)
    assert took >= HEADER_TIMEOUT_S * 0.9 and answer == b"", (answer[:200], took)


def test_slow_clients_hold_at_most_max_connections(redis_server, tmp_path):
    """MAX_CONNECTIONS connections trickling their heads: a request beyond them gets 503 at
    once, and is served again when they are gone."""
    api = ApiProcess(redis_server.url, tmp_path / "api.log", tmp_path / "models", MAX_CONNECTIONS="4")
    slow = []
    try:
        for _ in range(4):
            sock = socket.create_connection(("127.0.0.1", api.port))
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Slow: ")
            slow.append(sock)
        time.sleep(0.3)
        refused = httpx.get(api.url + "/healthz", timeout=5)
        assert refused.status_code == 503
        for sock in slow:
            sock.close()
        slow.clear()
        time.sleep(0.3)
        assert httpx.get(api.url + "/healthz", timeout=5).status_code == 200
    finally:
        for sock in slow:
            sock.close()
        api.stop()
