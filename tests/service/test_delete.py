"""DELETE of a well (its cards and its models) and of one card, over real HTTP."""

import json
from pathlib import Path

from modelstore import FLEET, ModelStore
from rodpump.wells import well_from_dict

from .conftest import WELL_01, measured_cards, poll_job, wait_for

FLEET_DIR = Path(__file__).resolve().parents[2] / "models"


def _register_with_model(http, model_dir, well_id: str) -> str:
    """A registered well with an active model of its own (the fleet model's graph, written to the
    store as a training would) and two stored cards."""
    assert http.put(f"/v1/wells/{well_id}", json=json.loads(WELL_01)).status_code in (200, 201)
    fleet = ModelStore(FLEET_DIR).active(FLEET)
    store = ModelStore(model_dir)
    version = store.write_version(well_id, fleet.onnx_path.read_bytes(), {**fleet.meta, "well_digest": None})
    store.activate(well_id, version.version)
    well = well_from_dict(http.get(f"/v1/wells/{well_id}").json()["well"])
    for card_id, card in zip(("c-1", "c-2"), measured_cards(well, ["normal", "gas_influence"])):
        answer = http.post(f"/v1/wells/{well_id}/cards", json={**card, "card_id": card_id})
        assert answer.status_code == 200 and answer.json()["model"] == version.version
    return version.version


def test_delete_a_well_removes_its_cards_and_models(http, api, model_dir):
    _register_with_model(http, model_dir, "del-w1")
    assert http.get("/v1/wells/del-w1/cards").json()["total"] == 2
    assert (model_dir / "del-w1").is_dir()

    deleted = http.delete("/v1/wells/del-w1")
    assert deleted.status_code == 204 and deleted.content == b""
    assert http.get("/v1/wells/del-w1").status_code == 404
    assert http.get("/v1/wells/del-w1/cards").status_code == 404
    assert http.get("/v1/wells/del-w1/cards/c-1").status_code == 404
    assert http.get("/v1/wells/del-w1/models").status_code == 404
    assert "del-w1" not in [w["well_id"] for w in http.get("/v1/wells", params={"limit": 500}).json()["items"]]
    assert not (model_dir / "del-w1").exists()
    assert not [p for p in model_dir.iterdir() if p.name.startswith(".deleted-")]
    again = http.delete("/v1/wells/del-w1")
    assert again.status_code == 404 and again.json()["error"]["code"] == "not_found"

    # the same id registered again is a new well: no history, no model (the fleet answers)
    assert http.put("/v1/wells/del-w1", json=json.loads(WELL_01)).status_code == 201
    assert http.get("/v1/wells/del-w1/cards").json() == {"items": [], "total": 0, "offset": 0, "limit": 50}
    assert http.get("/v1/wells/del-w1/models").json()["versions"] == []
    well = well_from_dict(http.get("/v1/wells/del-w1").json()["well"])
    answer = http.post("/v1/wells/del-w1/cards", json={**measured_cards(well, ["normal"])[0], "card_id": "c-1"})
    assert answer.status_code == 200 and answer.json()["model"] == "fleet" and answer.json()["stored"]


def test_delete_one_card(http, api, model_dir):
    _register_with_model(http, model_dir, "del-w2")
    assert http.delete("/v1/wells/del-w2/cards/c-1").status_code == 204
    assert http.get("/v1/wells/del-w2/cards/c-1").status_code == 404
    history = http.get("/v1/wells/del-w2/cards").json()
    assert history["total"] == 1 and [c["card_id"] for c in history["items"]] == ["c-2"]
    missing = http.delete("/v1/wells/del-w2/cards/c-1")
    assert missing.status_code == 404 and missing.json()["error"]["code"] == "not_found"
    assert http.delete("/v1/wells/no-such-well/cards/c-2").status_code == 404
    assert http.delete("/v1/wells/del-w2/cards/bad%20id").status_code == 422
    # its id is free again: another card under it is a new diagnosis, not a 409 card_conflict
    well = well_from_dict(http.get("/v1/wells/del-w2").json()["well"])
    other = measured_cards(well, ["rod_parting"])[0]
    answer = http.post("/v1/wells/del-w2/cards", json={**other, "card_id": "c-1"})
    assert answer.status_code == 200 and answer.json()["stored"]
    assert http.get("/v1/wells/del-w2/models").json()["active"]  # the well's model is untouched


def test_deleting_a_well_stops_its_training(http, api, worker, model_dir):
    assert http.put("/v1/wells/del-w3", json=json.loads(WELL_01)).status_code in (200, 201)
    job_id = http.post("/v1/wells/del-w3/models", json={"per_condition": 24, "seed": 2}).json()["job_id"]
    assert http.delete("/v1/wells/del-w3").status_code == 204
    job = poll_job(http, job_id, until=("finished", "failed", "stopped"))
    # stopped, running or queued; had it finished first, its version could not be activated (no well)
    assert job["status"] in ("stopped", "failed") or not job["result"]["activated"]
    if job["status"] == "stopped":  # and it says why, for good
        assert job["error"] == {"type": "JobStopped", "message": "stopped: its well was deleted"}, job
        assert job["progress"]["stage"] == "stopped"
    assert ModelStore(model_dir).active_version("del-w3") is None
    # and the well's next training is a new job, not the stopped one
    assert http.put("/v1/wells/del-w3", json=json.loads(WELL_01)).status_code == 201
    wait_for(lambda: http.get(f"/v1/jobs/{job_id}").json()["status"] != "started", 30, what="the job to stop")
    second = http.post("/v1/wells/del-w3/models", json={"per_condition": 24, "seed": 2}).json()["job_id"]
    assert second != job_id
    assert http.delete("/v1/wells/del-w3").status_code == 204
