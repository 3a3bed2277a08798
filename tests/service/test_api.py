"""The service end to end: real HTTP, real Redis, a real worker process."""

import json

import numpy as np
import pytest

from rodpump.solver import simulate_conditions
from rodpump.wells import well_from_dict

from .conftest import WELL_01, poll_job


def test_health_and_readiness(http):
    assert http.get("/healthz").json() == {"status": "ok"}
    ready = http.get("/readyz")
    assert ready.status_code == 200
    assert ready.json() == {"ready": True, "checks": {"redis": "ok", "model_store": "ok"}}
    assert http.get("/openapi.json").json()["info"]["title"] == "rodpump"
    assert http.get("/docs").status_code == 200


def test_register_read_and_list_wells(http):
    data = json.loads(WELL_01)
    created = http.put("/v1/wells/api-w1", json=data)
    assert created.status_code == 201
    body = created.json()
    assert body["well_id"] == "api-w1"
    assert body["well"]["stroke_length_m"] == pytest.approx(5.8)
    assert body["well"]["rod_string"][0]["diameter_m"] == pytest.approx(0.022)
    assert body["summary"]["fluid_load_n"] > 0
    replaced = http.put("/v1/wells/api-w1", json=data)
    assert replaced.status_code == 200
    assert replaced.json()["created_at"] == body["created_at"]
    assert http.get("/v1/wells/api-w1").json()["well"] == body["well"]
    for i in range(3):
        assert http.put(f"/v1/wells/api-page-{i}", json=data).status_code == 201
    page = http.get("/v1/wells", params={"offset": 0, "limit": 2}).json()
    assert page["limit"] == 2 and len(page["items"]) == 2 and page["total"] >= 4
    ids = [w["well_id"] for w in http.get("/v1/wells", params={"limit": 500}).json()["items"]]
    assert ids == sorted(ids) and {"api-w1", "api-page-0", "api-page-2"} <= set(ids)


def test_field_units_are_accepted_and_stored_in_si(http):
    data = json.loads(WELL_01)
    data["stroke_length_in"] = data.pop("stroke_length_m") / 0.0254
    data["pump"] = {"plunger_diameter_in": 63 / 25.4, "depth_ft": 1930 / 0.3048}
    data["tubing_head_pressure_psi"] = 0.6e6 / 6894.757293168
    data.pop("tubing_head_pressure_mpa")
    stored = http.put("/v1/wells/api-field-units", json=data).json()["well"]
    assert stored["stroke_length_m"] == pytest.approx(5.8)
    assert stored["pump"]["depth_m"] == pytest.approx(1930)
    assert stored["tubing_head_pressure_pa"] == pytest.approx(0.6e6)


def test_simulation_job_matches_a_direct_solver_call(http, worker):
    assert http.put("/v1/wells/api-sim", json=json.loads(WELL_01)).status_code in (200, 201)
    request = {"conditions": ["normal", "gas_influence", "rod_parting"], "cards_per_condition": 2,
               "severity": [0.2, 0.8], "seed": 11, "points": 120}
    accepted = http.post("/v1/wells/api-sim/simulations", json=request)
    assert accepted.status_code == 202
    job_id = accepted.json()["job_id"]
    assert accepted.json()["status_url"] == f"/v1/jobs/{job_id}"
    job = poll_job(http, job_id)
    assert job["status"] == "finished", job
    assert job["progress"] == {"fraction": 1.0, "stage": "done"}
    assert job["enqueued_at"] and job["started_at"] and job["ended_at"]
    cards = job["result"]["cards"]
    assert [c["condition"] for c in cards] == ["normal"] * 2 + ["gas_influence"] * 2 + ["rod_parting"] * 2

    well = well_from_dict(http.get("/v1/wells/api-sim").json()["well"])
    direct = simulate_conditions(well, [c["condition"] for c in cards], np.array([c["severity"] for c in cards]),
                                 seed=11, points=120)
    for i, card in enumerate(cards):
        assert np.allclose(card["load_n"], direct.load[i], atol=0.1)
        assert np.allclose(card["position_m"], direct.position[i], atol=1e-4)
        assert card["liquid_rate_m3_per_day"] == pytest.approx(direct.liquid_rate[i])
    assert job["result"]["summary"]["cards"] == 6


def test_metrics_count_requests_and_jobs(http):
    """By route template, the card intake's (plain Starlette routes) as every other's."""
    http.get("/healthz")
    http.post("/v1/wells/no-such-well/cards", json={"position": [0.0, 1.0], "load": [1.0, 2.0]})
    http.post("/v1/diagnose", json={})
    text = http.get("/metrics").text
    assert 'rodpump_http_requests_total{method="GET",route="/healthz",status="200"}' in text
    assert 'rodpump_http_requests_total{method="POST",route="/v1/wells/{well_id}/cards",' in text
    assert 'rodpump_http_requests_total{method="POST",route="/v1/diagnose",' in text
    assert "rodpump_http_request_duration_seconds_bucket" in text
    assert 'rodpump_jobs{queue="simulate",state="finished"}' in text


def test_openapi_references_resolve(http):
    spec = http.get("/openapi.json").json()
    text = json.dumps(spec)
    import re

    for name in set(re.findall(r'"#/components/schemas/([^"]+)"', text)):
        assert name in spec["components"]["schemas"], name
    intake = spec["paths"]["/v1/wells/{well_id}/cards"]["post"]
    assert intake["requestBody"]
    # the intake's lean routes (service/routing.py) document their parameters as any route does
    assert {p["name"]: p["in"] for p in intake["parameters"]} == {"well_id": "path", "quantify": "query"}


def test_openapi_declares_the_api_key_schemes(http):
    spec = http.get("/openapi.json").json()
    schemes = spec["components"]["securitySchemes"]
    assert schemes["ApiKey"] == {"type": "apiKey", "in": "header", "name": "X-API-Key"}
    assert schemes["Bearer"]["scheme"] == "bearer"
    assert {"ApiKey": []} in spec["security"]
    assert spec["paths"]["/healthz"]["get"]["security"] == []  # the probes need no key
