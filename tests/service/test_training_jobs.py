"""Training jobs and the model they activate, through the real queue, worker and API: a well
replaced while its model trains, a rollback while a training runs, retries only for a worker's
death, and a retried job that had already stored its version."""

import json


from rodpump.wells import well_from_dict
from service.jobs import enqueue, job_by_id, queue
from service.services import TRAINING_LOCK
from service.settings import Settings

from .conftest import WELL_01, measured_cards, poll_job, wait_for

QUICK = {"per_condition": 8, "seed": 2, "calibrate": False}


def _train(http, well_id):
    accepted = http.post(f"/v1/wells/{well_id}/models", json=QUICK)
    assert accepted.status_code == 202, accepted.text
    return accepted.json()["job_id"]


def _trained(http, well_id):
    job = poll_job(http, _train(http, well_id), 180)
    assert job["status"] == "finished", job
    return job["result"]


def _well(**changes):
    return {**json.loads(WELL_01), **changes}


def test_a_replaced_well_is_answered_by_the_fleet_until_its_model_is_retrained(http, worker):
    assert http.put("/v1/wells/tj-replaced", json=_well()).status_code in (200, 201)
    assert _trained(http, "tj-replaced")["activated"]
    card = measured_cards(well_from_dict(_well()), ["normal"])[0]
    before = http.post("/v1/wells/tj-replaced/cards", json=card).json()
    assert before["model"] == "v0001" and "well_model_outdated" not in before["quality"]
    running = _train(http, "tj-replaced")
    faster = _well(strokes_per_minute=_well()["strokes_per_minute"] * 1.2)
    assert http.put("/v1/wells/tj-replaced", json=faster).status_code == 200  # while it trains
    job = poll_job(http, running, 180)
    assert job["status"] == "finished", job
    assert job["result"]["activated"] is False and "replaced" in job["result"]["not_activated"]
    models = http.get("/v1/wells/tj-replaced/models").json()
    assert models["active"] == "v0001" and [v["version"] for v in models["versions"]] == ["v0001", "v0002"]
    # both were trained for the well as it was: listed so, and neither can be activated for it now
    assert [v["for_registered_well"] for v in models["versions"]] == [False, False]
    refused = http.post("/v1/wells/tj-replaced/models/v0002/activate")
    assert refused.status_code == 409 and refused.json()["error"]["code"] == "model_for_replaced_well"
    assert http.get("/v1/wells/tj-replaced/models").json()["active"] == "v0001"
    outdated = http.post("/v1/wells/tj-replaced/cards", json=card)
    assert outdated.status_code == 200
    assert outdated.json()["model"] == "fleet" and "well_model_outdated" in outdated.json()["quality"]
    batch = http.post("/v1/cards:batch", json={"cards": [{"well_id": "tj-replaced", **card}]}).json()["results"][0]
    assert batch["model"] == "fleet" and "well_model_outdated" in batch["quality"]
    retrained = _trained(http, "tj-replaced")
    assert retrained["activated"] and retrained["version"] == "v0003"
    listed = http.get("/v1/wells/tj-replaced/models").json()["versions"]
    assert [v["for_registered_well"] for v in listed] == [False, False, True]
    after = http.post("/v1/wells/tj-replaced/cards", json=card).json()
    assert after["model"] == "v0003" and "well_model_outdated" not in after["quality"]


def test_the_training_lock_outlives_every_attempt_of_its_job(http, worker, redis_server):
    """While the lock is held a second POST returns the running job: a lock that expired during a
    retry would let a second training of the well start beside it."""
    assert http.put("/v1/wells/tj-lock", json=_well()).status_code in (200, 201)
    job_id = _train(http, "tj-lock")
    ttl = redis_server.client().ttl(TRAINING_LOCK.format("tj-lock"))
    # three attempts (JOB_RETRIES 2) of up to TRAIN_TIMEOUT_S 900 s each, and RQ's minute past it
    assert ttl > 3 * (900 + 60), ttl
    assert poll_job(http, job_id, 180)["status"] == "finished"


def test_a_training_that_ends_after_a_rollback_leaves_the_rollback(http, worker):
    assert http.put("/v1/wells/tj-rollback", json=_well()).status_code in (200, 201)
    assert _trained(http, "tj-rollback")["activated"]
    assert _trained(http, "tj-rollback")["version"] == "v0002"
    running = _train(http, "tj-rollback")
    rollback = http.post("/v1/wells/tj-rollback/models/v0001/activate")
    assert rollback.status_code == 200 and rollback.json()["active"] == "v0001"
    job = poll_job(http, running, 180)
    assert job["status"] == "finished", job
    result = job["result"]
    assert result["version"] == "v0003" and result["activated"] is False
    assert "from v0002 to v0001" in result["not_activated"]
    models = http.get("/v1/wells/tj-rollback/models").json()
    assert models["active"] == "v0001" and "v0003" in [v["version"] for v in models["versions"]]


def test_a_damaged_version_is_listed_refused_and_trained_past(http, worker, model_dir):
    """A version whose meta.json was truncated on disk does not break the well's listing (it is
    listed as damaged), is refused as a rollback target (409 model_invalid) rather than made the
    version every card then fails on, and does not stop the well's next training."""
    assert http.put("/v1/wells/tj-damaged", json=_well()).status_code in (200, 201)
    assert _trained(http, "tj-damaged")["version"] == "v0001"
    assert _trained(http, "tj-damaged")["version"] == "v0002"
    meta = model_dir / "tj-damaged" / "v0001" / "meta.json"
    meta.write_bytes(meta.read_bytes()[:500])
    listed = http.get("/v1/wells/tj-damaged/models")
    assert listed.status_code == 200, listed.text
    damaged = {v["version"]: v["damaged"] for v in listed.json()["versions"]}
    assert damaged["v0002"] is None and "meta.json is not JSON" in damaged["v0001"]
    refused = http.post("/v1/wells/tj-damaged/models/v0001/activate")
    assert refused.status_code == 409, refused.text
    assert refused.json()["error"]["code"] == "model_invalid" and refused.json()["error"]["field"] == "version"
    assert http.get("/v1/wells/tj-damaged/models").json()["active"] == "v0002"
    card = measured_cards(well_from_dict(_well()), ["normal"])[0]
    assert http.post("/v1/wells/tj-damaged/cards", json=card).json()["model"] == "v0002"
    assert _trained(http, "tj-damaged")["version"] == "v0003"


def test_a_retried_training_does_not_store_a_second_version(http, worker, redis_server):
    """A worker that dies after its job stored and activated the model leaves the job started; RQ
    enqueues the same job again (as ``Job.retry`` does). The second run stores nothing new."""
    assert http.put("/v1/wells/tj-retried", json=_well()).status_code in (200, 201)
    job_id = _train(http, "tj-retried")
    assert poll_job(http, job_id, 180)["result"]["version"] == "v0001"
    redis = redis_server.client()
    queue(redis, "train").enqueue_job(job_by_id(redis, job_id))
    wait_for(lambda: http.get(f"/v1/jobs/{job_id}").json()["status"] != "finished", 10, 0.01, "the re-run queued")
    again = poll_job(http, job_id, 180)
    assert again["status"] == "finished", again
    assert again["result"]["version"] == "v0001" and again["result"]["activated"]
    models = http.get("/v1/wells/tj-retried/models").json()
    assert [v["version"] for v in models["versions"]] == ["v0001"] and models["active"] == "v0001"


def test_a_job_that_raises_fails_once_with_its_error(http, worker, redis_server):
    """Retries are for a worker's death: an exception the job raises (here a ValueError: an
    inversion of a condition it does not cover) is not run again."""
    settings = Settings(redis_url=redis_server.url, job_retries=2)
    card = measured_cards(well_from_dict(_well()), ["normal"])[0]
    job = enqueue(redis_server.client(), settings, "invert", "worker.jobs.invert_production", _well(),
                  {"position_m": card["position"], "load_n": card["load"]}, "heavy_oil", kind="production", timeout=60)
    failed = poll_job(http, job.id, 60)
    assert failed["status"] == "failed"
    assert failed["error"]["type"] == "ValueError" and "heavy_oil" in failed["error"]["message"]
    runs = worker.log.read_text().count(f"job {job.id}: exception raised while executing")
    assert runs == 1, f"the job ran {runs} times"
