"""The OpenAPI document tells the truth about the service, over real HTTP: its errors are the
service's error model, every status a route answers is documented (and every documented one is
answered), each answer matches its documented schema, and every documented request example gets
its documented status."""

from __future__ import annotations

import copy
import re

import httpx
import pytest
from jsonschema import Draft202012Validator

from cli.serve import free_port

from .conftest import ApiProcess, RedisProcess

KEYS = {"scada": "k-scada-doc", "viewer": "k-viewer-doc", "operator": "k-operator-doc", "admin": "k-admin-doc"}
MAX_BODY_BYTES = 4096
MAX_BATCH_CARDS = 2
BATCH_BODY_BYTES = MAX_BATCH_CARDS * 13_000  # service.settings.BATCH_CARD_BYTES a card
METHODS = ("get", "put", "post", "delete", "patch")
# documented statuses these tests cannot make the service answer: a training job that can be
# neither started nor found (a race), a model version to activate or to refuse (it needs a training:
# tests/service/test_training_jobs.py provokes both), and the fleet model failing for a card of no
# well (no Redis involved)
UNPROVOKED = {
    ("POST", "/v1/wells/{well_id}/models"): {409},
    ("POST", "/v1/wells/{well_id}/models/{version}/activate"): {200, 409},
    ("POST", "/v1/diagnose"): {503},
}


@pytest.fixture(scope="module")
def own_api(tmp_path_factory):
    """An API with keys of every role, small body limits, METRICS_REQUIRE_KEY, and a Redis of its
    own (no worker: jobs it enqueues stay queued)."""
    base = tmp_path_factory.mktemp("openapi")
    redis = RedisProcess(base / "redis")
    (base / "redis").mkdir()
    redis.start()
    api = ApiProcess(redis.url, base / "api.log", base / "models",
                     API_KEYS=",".join(f"{key}:{role}" for role, key in KEYS.items()),
                     MAX_BODY_BYTES=str(MAX_BODY_BYTES), MAX_BATCH_CARDS=str(MAX_BATCH_CARDS),
                     METRICS_REQUIRE_KEY="true")
    yield api
    api.stop()
    redis.stop()


@pytest.fixture(scope="module")
def dead_api(tmp_path_factory):
    """An API whose Redis does not listen."""
    base = tmp_path_factory.mktemp("openapi-dead")
    api = ApiProcess(f"redis://127.0.0.1:{free_port()}/0", base / "api.log", base / "models")
    yield api
    api.stop()


@pytest.fixture(scope="module")
def spec(own_api):
    return httpx.get(own_api.url + "/openapi.json", timeout=30).json()


def operations(spec):
    for path, item in spec["paths"].items():
        for method, operation in item.items():
            if method in METHODS:
                yield method.upper(), path, operation


def validator(spec, schema):
    """A validator of ``schema`` whose ``#/components/...`` references resolve in ``spec``."""
    return Draft202012Validator({**copy.deepcopy(schema), "components": spec["components"]})


def json_schema(spec, response):
    content = response.get("content", {})
    media = content.get("application/json")
    return None if media is None else media.get("schema")


def body_examples(operation) -> dict:
    media = operation.get("requestBody", {}).get("content", {}).get("application/json", {})
    examples = {name: example["value"] for name, example in media.get("examples", {}).items()}
    if "example" in media:
        examples["example"] = media["example"]
    return examples


def fill(template: str, values: dict) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: values[m.group(1)], template)


def send(api, method, path, role=None, body=None, raw=None, params=None):
    headers = {"X-API-Key": KEYS.get(role, role)} if role else {}  # a role's key, or a key as given
    if raw is not None:
        headers["content-type"] = "application/json"
    return httpx.request(method, api.url + path, headers=headers, json=body, content=raw, params=params, timeout=30)


def assert_documented(spec, method, template, operation, answer):
    """The answer's status is documented for the operation, and its JSON body is what the
    document says it is."""
    responses = operation["responses"]
    status = str(answer.status_code)
    assert status in responses, f"{method} {template} answered {status} (undocumented): {answer.text[:300]}"
    schema = json_schema(spec, responses[status])
    if schema and answer.headers.get("content-type", "").startswith("application/json"):
        errors = sorted(validator(spec, schema).iter_errors(answer.json()), key=str)
        assert not errors, f"{method} {template} {status}: {errors[0].message} in {answer.text[:300]}"


def test_the_document_answers_errors_with_the_service_error_model(spec):
    schemas = spec["components"]["schemas"]
    assert "HTTPValidationError" not in schemas and "ValidationError" not in schemas  # FastAPI's {"detail": [...]}
    assert set(schemas["ErrorResponse"]["properties"]) == {"error"}
    assert set(schemas["ErrorDetail"]["required"]) == {"code", "message"}
    for method, path, operation in operations(spec):
        for status, response in operation["responses"].items():
            if int(status) < 400 or (path, status) == ("/readyz", "503"):
                continue
            assert json_schema(spec, response) == {"$ref": "#/components/schemas/ErrorResponse"}, (method, path, status)
            example = response["content"]["application/json"]["example"]
            validator(spec, {"$ref": "#/components/schemas/ErrorResponse"}).validate(example)


def test_put_of_a_well_documents_201_on_create_and_200_on_replace(spec):
    responses = spec["paths"]["/v1/wells/{well_id}"]["put"]["responses"]
    for status in ("200", "201"):
        assert json_schema(spec, responses[status]) == {"$ref": "#/components/schemas/WellOut"}
    assert responses["201"]["description"].startswith("Created")
    assert responses["200"]["description"].startswith("Replaced")


def test_every_documented_request_example_gets_the_documented_status(spec, own_api):
    """Each documented body example, posted as documented (path parameters from their own
    examples), answers the operation's documented success, and the answer is what the document
    says; a well's first PUT creates it (201), a second replaces it (200)."""
    posted = []
    ops = sorted(operations(spec), key=lambda op: op[0] != "PUT")  # the wells first: the others need them
    for method, template, operation in ops:
        examples = body_examples(operation)
        if not examples:
            continue
        values = {p["name"]: next(iter(p["examples"].values()))["value"]
                  for p in operation.get("parameters", []) if p["in"] == "path"}
        success = sorted(s for s in operation["responses"] if s.startswith("2"))
        for name, example in examples.items():
            answer = send(own_api, method, fill(template, values), "admin", body=example)
            if method == "PUT":
                assert success == ["200", "201"]
                expected = 201 if not any(p[:2] == (method, template) for p in posted) else 200
            else:
                assert len(success) == 1, (method, template, success)
                expected = int(success[0])
            assert answer.status_code == expected, (method, template, name, answer.text[:500])
            assert_documented(spec, method, template, operation, answer)
            if template == "/v1/cards:batch":
                assert answer.json()["failed"] == 0, answer.text[:500]
            posted.append((method, template, name))
    documented = {(m, p) for m, p, _ in posted}
    assert {("PUT", "/v1/wells/{well_id}"), ("POST", "/v1/wells/{well_id}/cards"), ("POST", "/v1/cards:batch"),
            ("POST", "/v1/diagnose"), ("POST", "/v1/wells/{well_id}/models"),
            ("POST", "/v1/wells/{well_id}/simulations")} <= documented
    assert sum(p[:2] == ("PUT", "/v1/wells/{well_id}") for p in posted) >= 2  # both 201 and 200 seen


GOOD = {"well_id": "probe-w", "card_id": "probe-c", "version": "v0001"}
UNKNOWN = {"well_id": "no-such-well", "card_id": "no-such-card", "job_id": "nosuchjob", "version": "v9999"}
INVALID = {"well_id": "-bad", "card_id": "bad!card", "job_id": "bad.job", "version": "x1"}


def probes(spec, method, operation, template, job_id):
    """Requests to provoke every answer a route has: (path, role, body, raw, params)."""
    good = fill(template, {**GOOD, "job_id": job_id})
    examples = body_examples(operation)
    body = next(iter(examples.values())) if examples else None
    intake = (method, template) == ("POST", "/v1/wells/{well_id}/cards")
    if intake:
        body = {**body, "card_id": GOOD["card_id"]}
    yield good, "admin", body, None, None
    for role in (*KEYS, None, "no-such-key"):
        yield good, role, body, None, None
    for name in re.findall(r"\{(\w+)\}", template):
        unknown = UNKNOWN[name] + ("-put" if method == "PUT" else "")  # a PUT creates its well
        yield fill(template, {**GOOD, "job_id": job_id, name: unknown}), "admin", body, None, None
        yield fill(template, {**GOOD, "job_id": job_id, name: INVALID[name]}), "admin", body, None, None
    for parameter in operation.get("parameters", []):
        if parameter["in"] == "query":
            yield good, "admin", body, None, {parameter["name"]: "-1" if "integer" in str(parameter) else "maybe"}
    if "requestBody" in operation:
        limit = BATCH_BODY_BYTES if template == "/v1/cards:batch" else MAX_BODY_BYTES
        yield good, "admin", None, b"{not json", None
        yield good, "admin", None, b"[" + b" " * limit + b"]", None
        yield good, "admin", None, b"[]", None
    if intake:  # another card under a stored card_id
        yield good, "admin", {**body, "load": [x * 1.01 for x in body["load"]]}, None, None
    if template == "/v1/cards:batch":  # more than MAX_BATCH_CARDS
        yield good, "admin", {"cards": body["cards"][:1] * (MAX_BATCH_CARDS + 1)}, None, None


def test_every_route_documents_every_status_it_answers(spec, own_api, dead_api):
    """Every route, provoked every way (each role and none, unknown and invalid ids, bad query
    values, bodies not JSON, too large or no batch, a conflicting card, Redis down): each answer
    is documented, its body as documented, and each documented status is answered."""
    well = next(iter(body_examples(spec["paths"]["/v1/wells/{well_id}"]["put"]).values()))
    assert send(own_api, "PUT", f"/v1/wells/{GOOD['well_id']}", "admin", body=well).status_code == 201
    simulation = body_examples(spec["paths"]["/v1/wells/{well_id}/simulations"]["post"])
    job_id = send(own_api, "POST", f"/v1/wells/{GOOD['well_id']}/simulations", "admin",
                  body=next(iter(simulation.values()))).json()["job_id"]
    card = next(iter(body_examples(spec["paths"]["/v1/wells/{well_id}/cards"]["post"]).values()))
    assert send(own_api, "POST", f"/v1/wells/{GOOD['well_id']}/cards", "admin",
                body={**card, "card_id": GOOD["card_id"]}).status_code == 200
    seen: dict[tuple[str, str], set[int]] = {}
    # the deletes last, the well's after its card's: they take away what the others are probed on
    last = lambda op: (op[0] == "DELETE", op[:2] == ("DELETE", "/v1/wells/{well_id}"))  # noqa: E731
    for method, template, operation in sorted(operations(spec), key=last):
        answers = []
        for path, role, body, raw, params in probes(spec, method, operation, template, job_id):
            answers.append(send(own_api, method, path, role, body, raw, params))
        body = next(iter(body_examples(operation).values()), None)
        answers.append(send(dead_api, method, fill(template, {**GOOD, "job_id": job_id}), body=body))
        for answer in answers:
            assert_documented(spec, method, template, operation, answer)
        seen[method, template] = {a.status_code for a in answers}
    for method, template, operation in operations(spec):
        documented = {int(s) for s in operation["responses"]}
        unanswered = documented - seen[method, template]
        assert unanswered == UNPROVOKED.get((method, template), set()), (method, template, sorted(unanswered))


def test_a_route_that_declares_no_422_is_documented_with_the_error_model_all_the_same():
    from fastapi import FastAPI

    from service.openapi import install_openapi

    app = FastAPI()

    @app.get("/things/{number}")
    def thing(number: int) -> dict:
        return {}

    install_openapi(app)
    spec = app.openapi()
    answer = spec["paths"]["/things/{number}"]["get"]["responses"]["422"]
    assert answer["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/ErrorResponse"}
    assert "HTTPValidationError" not in spec["components"]["schemas"]
    assert "ValidationError" not in spec["components"]["schemas"]
    assert "ErrorResponse" in spec["components"]["schemas"] and "ErrorDetail" in spec["components"]["schemas"]
