"""Training a well's model through the real queue, and SCADA card intake against the real app:
real Redis, a real worker, real ONNX files loaded by onnxruntime; classification of a batch of
cards with different models."""

import json
import threading
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest
from fastapi import FastAPI
from redis import Redis
from redis.client import Pipeline

from rodpump.conditions import CONDITION_IDS, INCOMPLETE_FILLAGE, SHAPE_ALIKE
from rodpump.confidence import UNCERTAIN
from rodpump.solver import simulate_conditions
from rodpump.wells import well_from_dict, well_to_dict
from service import store
from service.diagnosis import check_cards, classify, public
from service.errors import ApiError, NotFound
from service.metrics import Metrics
from service.registry import LoadedModel, ModelRegistry
from service.schemas import CardIn
from service.services import SubmittedCard, diagnose_submitted, diagnosed_condition, diagnosis_caption
from service.settings import Settings
from tests.conftest import load_example

from .conftest import WELL_01, WELL_ID, measured_cards

CLEAR = ["normal", "standing_valve_failure", "traveling_valve_failure", "rod_parting", "gas_lock",
         "insufficient_liquid", "pump_sticking"]


def test_training_job_stores_and_activates_a_model(http, trained, model_dir):
    well, job, stages = trained
    seen = [s for s in stages if s in ("simulating", "features", "training", "exporting", "validating", "done")]
    assert seen[0] in ("queued", "simulating") or seen[0] == "simulating"
    assert "simulating" in seen and "training" in seen and seen[-1] == "done"
    assert seen == sorted(seen, key=["simulating", "features", "training", "exporting", "validating",
                                     "done"].index)
    models = http.get(f"/v1/wells/{WELL_ID}/models").json()
    assert models["active"] == job["result"]["version"] == "v0001"
    version = models["versions"][0]
    assert version["classifier"] == "ensemble"  # the three classifiers of the best feature set, averaged
    assert version["feature_set"] in ("ifd", "icm", "ifcc")
    assert version["validation"]["accuracy"] > 0.9
    assert set(version["validation"]["per_class_recall"]) == set(CONDITION_IDS)
    assert len(version["candidates"]) == 12  # 3 classifiers x 3 feature sets, and each set's ensemble
    meta = json.loads((model_dir / WELL_ID / "v0001" / "meta.json").read_text())
    assert meta["export_check"]["label_mismatches"] == 0
    assert meta["export_check"]["max_probability_difference"] <= 1e-4
    assert meta["classes"] == list(CONDITION_IDS) and meta["well"]["pump"]["depth_m"] == pytest.approx(1930)
    assert (model_dir / WELL_ID / "v0001" / "model.onnx").stat().st_size > 0


def test_cards_are_diagnosed_by_the_well_model(http, trained):
    well, _, _ = trained
    for cid, card in zip(CLEAR, measured_cards(well, CLEAR)):
        answer = http.post(f"/v1/wells/{WELL_ID}/cards", json=card)
        assert answer.status_code == 200, answer.text
        body = answer.json()
        assert body["model"] == "v0001"
        assert body["condition"] == cid, (cid, sorted(body["probabilities"].items(), key=lambda kv: -kv[1])[:3])
        assert body["one_of"] == []  # read against its own well's static loads, a well model tells all apart
        assert set(body["probabilities"]) == set(CONDITION_IDS)
        assert sum(body["probabilities"].values()) == pytest.approx(1.0, abs=1e-3)
        assert body["latency_ms"] < 1000


def test_field_units_and_sample_times(http, trained):
    well, _, _ = trained
    card = measured_cards(well, ["standing_valve_failure"])[0]
    n = len(card["position"])
    field = {"position": (np.array(card["position"]) / 0.0254).tolist(), "position_unit": "in",
             "load": (np.array(card["load"]) / 4.4482216152605).tolist(), "load_unit": "lbf",
             "time": (np.arange(n) * well.period / n + 1000.0).tolist(), "measured_at": "2026-12-01T10:00:00Z"}
    body = http.post(f"/v1/wells/{WELL_ID}/cards", json=field).json()
    assert body["condition"] == "standing_valve_failure"
    assert body["measured_at"] == "2026-12-01T10:00:00.000Z"  # the service's one format (service.timestamps)
    assert "rate_mismatch" not in body["quality"]
    # the same card at half the registered rate: its times say the well pumps slower than registered
    slow = {**field, "time": (np.arange(n) * 2 * well.period / n).tolist(), "measured_at": "2026-12-01T10:01:00Z"}
    assert "rate_mismatch" in http.post(f"/v1/wells/{WELL_ID}/cards", json=slow).json()["quality"]


def test_card_id_is_idempotent_and_history_is_kept(http, trained):
    well, _, _ = trained
    card = {**measured_cards(well, ["normal"])[0], "card_id": "scada-123", "measured_at": "2026-12-02T00:00:00Z"}
    first = http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()
    assert first["stored"] is True
    again = http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()
    assert again["stored"] is False and again["condition"] == first["condition"]
    assert again["probabilities"] == first["probabilities"]
    detail = http.get(f"/v1/wells/{WELL_ID}/cards/scada-123").json()
    assert detail["condition"] == first["condition"] and len(detail["card"]["load_n"]) == len(card["load"])
    history = http.get(f"/v1/wells/{WELL_ID}/cards", params={"limit": 500}).json()
    ids = [item["card_id"] for item in history["items"]]
    assert "scada-123" in ids and history["total"] >= 2
    plot = http.get(f"/v1/wells/{WELL_ID}/cards/scada-123/plot.png")
    assert plot.status_code == 200 and plot.headers["content-type"] == "image/png"
    assert plot.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert http.get(f"/v1/wells/{WELL_ID}/cards/nope").status_code == 404


def test_a_different_card_under_a_stored_card_id_is_a_conflict(http, trained):
    """Controllers' card counters reset and roll over: a card_id already stored with another card is
    a 409, alone, in a batch and twice within one batch; the same card again is its stored answer."""
    well, _, _ = trained
    card, other = ({**c, "card_id": "counter-7"} for c in measured_cards(well, ["normal", "rod_parting"]))
    first = http.post(f"/v1/wells/{WELL_ID}/cards", json=card)
    assert first.status_code == 200 and first.json()["stored"] is True
    conflict = http.post(f"/v1/wells/{WELL_ID}/cards", json=other)
    assert conflict.status_code == 409, conflict.text
    assert conflict.json()["error"]["code"] == "card_conflict" and conflict.json()["error"]["field"] == "card_id"
    again = http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()
    assert again["stored"] is False and again["probabilities"] == first.json()["probabilities"]
    assert "card_digest" not in again
    assert http.get(f"/v1/wells/{WELL_ID}/cards/counter-7").json()["condition"] == first.json()["condition"]
    batch = http.post("/v1/cards:batch", json={"cards": [{"well_id": WELL_ID, **other}, {"well_id": WELL_ID, **card}]})
    assert [r.get("error", {}).get("code") for r in batch.json()["results"]] == ["card_conflict", None]
    twice = [{"well_id": WELL_ID, **c, "card_id": "counter-8"} for c in (card, other, card)]
    results = http.post("/v1/cards:batch", json={"cards": twice}).json()["results"]
    assert [r.get("stored") for r in results] == [True, None, False]
    assert results[1]["error"]["code"] == "card_conflict"


def test_quality_flags(http, trained):
    well, _, _ = trained
    card = measured_cards(well, ["normal"])[0]
    few = {"position": card["position"][::5], "load": card["load"][::5]}  # 80 points
    assert "few_points" in http.post(f"/v1/wells/{WELL_ID}/cards", json=few).json()["quality"]
    short = {"position": (np.array(card["position"]) * 0.5).tolist(), "load": card["load"]}
    assert "stroke_mismatch" in http.post(f"/v1/wells/{WELL_ID}/cards", json=short).json()["quality"]
    offset = {"position": card["position"], "load": (np.array(card["load"]) - 40000).tolist()}
    assert "load_offset_suspected" in http.post(f"/v1/wells/{WELL_ID}/cards", json=offset).json()["quality"]
    half = len(card["position"]) // 2
    open_card = {"position": card["position"][:half + 60], "load": card["load"][:half + 60]}
    assert "not_closed" in http.post(f"/v1/wells/{WELL_ID}/cards", json=open_card).json()["quality"]


def test_a_replaced_well_applies_to_the_next_card(http, trained):
    """A PUT applies to the next card."""
    well, _, _ = trained
    card = measured_cards(well, ["normal"])[0]
    data = json.loads(WELL_01)
    assert http.put("/v1/wells/diag-replaced", json=data).status_code in (200, 201)
    assert "stroke_mismatch" not in http.post("/v1/wells/diag-replaced/cards", json=card).json()["quality"]
    assert http.put("/v1/wells/diag-replaced", json={**data, "stroke_length_m": 2 * data["stroke_length_m"]}
                    ).status_code == 200
    assert "stroke_mismatch" in http.post("/v1/wells/diag-replaced/cards", json=card).json()["quality"]


def test_batch_of_many_wells(http, trained):
    well, _, _ = trained
    cards = measured_cards(well, ["normal", "rod_parting", "traveling_valve_failure"])
    items = [{"well_id": WELL_ID, **c} for c in cards]
    items.append({"well_id": "no-such-well", **cards[0]})
    items.append({"well_id": WELL_ID, "position": cards[0]["position"][:10], "load": cards[0]["load"][:10]})
    items.append({"well_id": "diag-fleet-only", **cards[1]})
    assert http.put("/v1/wells/diag-fleet-only", json=json.loads(WELL_01)).status_code in (200, 201)
    body = http.post("/v1/cards:batch", json={"cards": items}).json()
    results = body["results"]
    assert [r["index"] for r in results] == list(range(len(items)))
    assert [r.get("condition") for r in results[:3]] == ["normal", "rod_parting", "traveling_valve_failure"]
    assert results[3]["error"]["code"] == "not_found"
    # named within the batch, as a wrongly typed item's field is
    assert results[4]["error"]["field"] == "cards[4].position" and "points" in results[4]["error"]["message"]
    assert results[4]["error"]["message"].startswith("cards[4].position: ")
    assert results[5]["model"] == "fleet"
    assert body["diagnosed"] == 4 and body["failed"] == 2


def test_card_ids_are_per_well_within_one_batch(http, trained):
    well, _, _ = trained
    assert http.put("/v1/wells/diag-other", json=json.loads(WELL_01)).status_code in (200, 201)
    card = measured_cards(well, ["gas_influence"])[0]
    items = [{"well_id": w, "card_id": "same-id", **card} for w in (WELL_ID, "diag-other", WELL_ID)]
    first = http.post("/v1/cards:batch", json={"cards": items}).json()["results"]
    # the same id in two wells is two cards; twice in one well, the second answer is the first's
    assert [r["stored"] for r in first] == [True, True, False]
    assert first[2]["probabilities"] == first[0]["probabilities"]
    again = http.post("/v1/cards:batch", json={"cards": items}).json()["results"]
    assert [r["stored"] for r in again] == [False, False, False]
    assert [r["condition"] for r in again] == [r["condition"] for r in first]
    for well_id in (WELL_ID, "diag-other"):
        detail = http.get(f"/v1/wells/{well_id}/cards/same-id")
        assert detail.status_code == 200 and detail.json()["well_id"] == well_id


def test_a_broken_model_fails_its_own_wells_cards_only(http, trained, model_dir):
    from modelstore import ModelStore

    well, _, _ = trained
    store = ModelStore(model_dir)
    current = store.load(WELL_ID, store.active_version(WELL_ID))
    assert http.put("/v1/wells/diag-outdated", json=json.loads(WELL_01)).status_code in (200, 201)
    outdated = store.write_version("diag-outdated", current.onnx_path.read_bytes(),
                                   {**current.meta, "feature_version": "0"})
    store.activate("diag-outdated", outdated.version)
    cards = measured_cards(well, ["normal", "rod_parting"])
    items = [{"well_id": "diag-outdated", **cards[0]}, {"well_id": WELL_ID, **cards[1]}]
    results = http.post("/v1/cards:batch", json={"cards": items}).json()["results"]
    assert results[0]["error"]["code"] == "model_outdated"
    assert results[1]["condition"] == "rod_parting"
    single = http.post("/v1/wells/diag-outdated/cards", json=cards[0])
    assert single.status_code == 503 and single.json()["error"]["code"] == "model_outdated"
    # a bad card is refused for what it is (422, not to be retried), whatever the model
    bad = http.post("/v1/wells/diag-outdated/cards", json={**cards[0], "load": cards[0]["load"][:-1]})
    assert bad.status_code == 422 and bad.json()["error"]["field"] == "load"
    # a model file onnxruntime cannot load fails its well's cards, not the others in the batch
    assert http.put("/v1/wells/diag-corrupt", json=json.loads(WELL_01)).status_code in (200, 201)
    corrupt = store.write_version("diag-corrupt", b"\x08\x07 not a model", current.meta)
    store.activate("diag-corrupt", corrupt.version)
    items = [{"well_id": "diag-corrupt", **cards[0]}, {"well_id": WELL_ID, **cards[1]}, {**cards[1], "well_id": WELL_ID}]
    results = http.post("/v1/cards:batch", json={"cards": items}).json()["results"]
    assert results[0]["error"]["code"] == "model_invalid"
    assert [r["condition"] for r in results[1:]] == ["rod_parting", "rod_parting"]


def test_a_well_named_fleet_has_its_own_model_and_the_fleet_keeps_its(trained, model_dir, redis_server, tmp_path):
    """A well named ``fleet`` trained (here: diag-1's model copied under that name into a fresh
    API's store) answers its own cards; every other card and /v1/diagnose keep the fleet model."""
    import shutil

    import httpx

    from modelstore import FLEET, FLEET_LOADS, ModelStore

    from .conftest import ApiProcess

    well, _, _ = trained
    own = ModelStore(model_dir).active(WELL_ID)
    fleet = ModelStore(Path(__file__).resolve().parents[2] / "models").active(FLEET)
    fleet_loads = ModelStore(Path(__file__).resolve().parents[2] / "models").active(FLEET_LOADS)
    assert own.meta["feature_set"] != fleet.meta["feature_set"]  # the two answers can be told apart
    shutil.copytree(own.path, tmp_path / "models" / FLEET / own.version)
    ModelStore(tmp_path / "models").activate(FLEET, own.version)
    api = ApiProcess(redis_server.url, tmp_path / "api.log", tmp_path / "models")
    try:
        with httpx.Client(base_url=api.url, timeout=30) as client:
            for well_id in (FLEET, "diag-not-fleet"):
                assert client.put(f"/v1/wells/{well_id}", json=json.loads(WELL_01)).status_code in (200, 201)
            card = measured_cards(well, ["normal"])[0]
            answer = client.post("/v1/diagnose", json=card).json()
            assert (answer["model"], answer["feature_set"]) == ("fleet", fleet.meta["feature_set"]), answer
            # a registered well without its own model: the fleet's, reading its cards against its rods' loads
            answer = client.post("/v1/wells/diag-not-fleet/cards", json=card).json()
            assert (answer["model"], answer["feature_set"]) == ("fleet", fleet_loads.meta["feature_set"]), answer
            answer = client.post(f"/v1/wells/{FLEET}/cards", json=card).json()
            assert (answer["model"], answer["feature_set"]) == (own.version, own.meta["feature_set"]), answer
    finally:
        api.stop()


def test_diagnose_without_a_well_uses_the_fleet_model(http, trained):
    well, _, _ = trained
    body = http.post("/v1/diagnose", json=measured_cards(well, ["insufficient_liquid"])[0]).json()
    assert body["model"] == "fleet" and body["well_id"] is None
    assert body["stored"] is False  # a card of no well is answered, not kept
    assert body["feature_set"] in ("shape", "fd", "cm", "fcc")
    assert len(body["probabilities"]) == 16


def _described(well) -> dict:
    """What a client knows of a well and sends with a card of no registered well: rods and pump."""
    return {"rod_string": well_to_dict(well)["rod_string"],
            "pump": {"plunger_diameter_m": well.pump.plunger_diameter, "depth_m": well.pump.depth}}


def test_diagnose_with_the_wells_rod_string_and_pump_reads_the_card_against_their_loads(http, trained):
    """A card of no registered well that comes with its rod string and pump is answered by the
    fleet model that reads it against their static loads (``shape_loads``): a parted rod's card,
    which hangs below the rods' buoyant weight, and a failed travelling valve's, which carries the
    rods alone, are then placed by their load level; without it, the fleet's ``shape`` model answers."""
    well, _, _ = trained
    for condition in ("rod_parting", "standing_valve_failure"):
        card = measured_cards(well, [condition])[0]
        alone = http.post("/v1/diagnose", json=card).json()
        with_loads = http.post("/v1/diagnose", json=card | {"well": _described(well)})
        assert with_loads.status_code == 200, with_loads.text
        body = with_loads.json()
        assert body["model"] == "fleet" and body["feature_set"] == "shape_loads" and body["stored"] is False
        assert alone["feature_set"] != "shape_loads"
        assert body["condition"] == condition, sorted(body["probabilities"].items(), key=lambda kv: -kv[1])[:3]
        assert body["probabilities"][condition] > alone["probabilities"][condition]


@pytest.mark.parametrize(("change", "field"), [
    (lambda w: w["pump"].pop("depth_m"), "well.pump.depth"),
    (lambda w: w["rod_string"][0].update(length_m=1.0), "well.rod_string"),
    (lambda w: w.update(stroke_length_m=3.0), "well.stroke_length_m"),
    (lambda w: w["rod_string"][0].update(material="wood"), "well.rod_string[0].material"),
    (lambda w: w["pump"].update(depth_m=10**400), "well.pump.depth_m"),  # an int beyond a float: not a 500
    (lambda w: w.update(survey={"measured_depth_m": [0, 100], "inclination_deg": [0, 10], "azimuth_deg": [0, 0]}),
     "well.survey.measured_depth_m"),  # a survey that stops above the rods' end
])
def test_a_described_well_that_is_not_one_is_refused_naming_its_field(http, trained, change, field):
    well, _, _ = trained
    described = _described(well)
    change(described)
    answer = http.post("/v1/diagnose", json=measured_cards(well, ["normal"])[0] | {"well": described})
    assert answer.status_code == 422, answer.text
    assert answer.json()["error"]["code"] == "invalid_well" and answer.json()["error"]["field"] == field
    bad_type = http.post("/v1/diagnose", json=measured_cards(well, ["normal"])[0] | {"well": [1, 2]})
    assert bad_type.status_code == 422 and bad_type.json()["error"]["field"] == "well"


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda c: c.update(load=c["load"][:-1]), "load"),
        (lambda c: c.update(position=c["position"][:30], load=c["load"][:30]), "position"),
        (lambda c: c.update(position=c["position"] * 20, load=c["load"] * 20), "position"),
        (lambda c: c.update(position=[1.0] * len(c["position"])), "position"),
        (lambda c: c.update(time=[0.0] * len(c["position"])), "time[1]"),
        (lambda c: c.update(load_unit="tonne"), "load_unit"),
        (lambda c: c.update(position_unit="furlong"), "position_unit"),
        (lambda c: c.update(load=[x * 1000 for x in c["load"]]), "load"),
        (lambda c: c.update(load=["heavy"] * len(c["load"])), "load[0]"),
        (lambda c: c.update(colour="red"), "colour"),
        (lambda c: c.update(card_id="has spaces"), "card_id"),
    ],
)
def test_bad_cards_are_refused_naming_the_field(http, trained, change, field):
    well, _, _ = trained
    card = measured_cards(well, ["normal"])[0]
    change(card)
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", json=card)
    assert answer.status_code == 422, answer.text
    assert answer.json()["error"]["field"] == field


def test_nan_in_a_card(http, trained):
    well, _, _ = trained
    card = measured_cards(well, ["normal"])[0]
    text = json.dumps(card).replace(str(card["load"][5]), "NaN", 1)
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", content=text, headers={"content-type": "application/json"})
    assert answer.status_code == 422
    assert answer.json()["error"]["field"] in ("load[5]", "load")


def test_activation_switches_versions_without_failed_requests(http, trained, model_dir):
    from modelstore import ModelStore

    well, _, _ = trained
    store = ModelStore(model_dir)
    current = store.load(WELL_ID, "v0001")
    copy = store.write_version(WELL_ID, current.onnx_path.read_bytes(), {**current.meta, "note": "copy"})
    card = measured_cards(well, ["normal"])[0]
    seen, failures, stop = set(), [], threading.Event()

    def post_cards():
        import httpx

        with httpx.Client(base_url=str(http.base_url), timeout=30) as client:
            while not stop.is_set():
                r = client.post(f"/v1/wells/{WELL_ID}/cards", json=card)
                if r.status_code != 200:
                    failures.append(r.text)
                else:
                    seen.add(r.json()["model"])

    threads = [threading.Thread(target=post_cards) for _ in range(3)]
    for t in threads:
        t.start()
    try:
        import time

        deadline = time.monotonic() + 20
        while "v0001" not in seen and time.monotonic() < deadline:
            time.sleep(0.02)
        activated = http.post(f"/v1/wells/{WELL_ID}/models/{copy.version}/activate")
        assert activated.status_code == 200 and activated.json()["active"] == copy.version
        deadline = time.monotonic() + 20
        while copy.version not in seen and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert failures == []
    assert seen == {"v0001", copy.version}
    # rollback
    assert http.post(f"/v1/wells/{WELL_ID}/models/v0001/activate").json()["active"] == "v0001"
    assert http.post(f"/v1/wells/{WELL_ID}/models/v0999/activate").status_code == 404
    assert http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()["model"] == "v0001"


def test_metrics_count_the_intake(http, trained):
    from prometheus_client.parser import text_string_to_metric_families

    def samples():
        return {(s.name, tuple(sorted(s.labels.items()))): s.value
                for family in text_string_to_metric_families(http.get("/metrics").text) for s in family.samples}

    well, _, _ = trained
    before = samples()
    card = dict(measured_cards(well, ["rod_parting"])[0], card_id="metrics-1")
    assert http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()["stored"] is True
    assert http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()["stored"] is False
    assert http.post(f"/v1/wells/{WELL_ID}/cards", json={**card, "card_id": "metrics-2", "load": card["load"][:5]}).status_code == 422
    after = samples()

    def grew(name, **labels):
        key = (name, tuple(sorted(labels.items())))
        return after.get(key, 0) - before.get(key, 0)

    assert grew("rodpump_cards_total", outcome="diagnosed") == 1
    assert grew("rodpump_cards_total", outcome="stored") == 1
    assert grew("rodpump_cards_total", outcome="rejected") == 1
    assert grew("rodpump_card_conditions_total", condition="rod_parting", model="well") == 1
    assert grew("rodpump_intake_batch_cards_count") == 3


FLEET_DIR = Path(__file__).resolve().parents[2] / "models"


class _Cards:  # what classify reads of CheckedCards
    def __init__(self, position, load):
        self.position, self.load = position, load
        self.quality = [[] for _ in position]

    def __len__(self):
        return len(self.position)


def test_models_of_one_feature_set_with_and_without_static_loads(tmp_path):
    """A well model trained on the fleet's shape set carries static loads, the fleet model none:
    in one batch, in either order, each card gets its own model's answer."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    well = LoadedModel("w1", "v0001", {**fleet.meta, "static_loads": {"static_load_min": 2e4, "fluid_load": 4e4}},
                       fleet.session)
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "rod_parting", "gas_lock"], 0.6, points=200)
    cards = _Cards(r.position, r.load)
    for models in ([well, fleet, well], [fleet, well, fleet]):
        # the same graph, but a well model answers no group of alike conditions as one
        # (LoadedModel.alike): each card is compared with its own model's answer to it alone
        alone = [classify([model], _Cards(r.position[k:k + 1], r.load[k:k + 1]))[0] for k, model in enumerate(models)]
        assert classify(models, cards) == alone


def test_an_unservable_model_answers_its_own_cards_only(tmp_path):
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    refused = ApiError(503, "model_outdated", "old features")
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "rod_parting"], 0.6, points=200)
    out = classify([refused, fleet], _Cards(r.position, r.load))
    # the other card gets the fleet model's answer: one of its conditions, or uncertain
    assert out[0] is refused and out[1][0] in [*fleet.meta["classes"], UNCERTAIN]
    assert np.isclose(sum(out[1][1].values()), 1.0, atol=1e-3)


def test_a_card_whose_shape_has_no_finite_description_is_refused_not_answered_with_nan(tmp_path):
    """The intake refuses the cards it knows to be degenerate (a spike, no downstroke); one that
    gets through all the same is refused by the diagnosis (422 naming the position), never
    answered with NaN probabilities; the card beside it is answered as ever."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "normal"], 0.6, points=200)
    position = r.position.copy()
    position[0, -1] = position[0].max() + 0.01  # its top at its last sample: no downstroke at all
    out = classify([fleet, fleet], _Cards(position, r.load))
    assert isinstance(out[0], ApiError) and (out[0].status, out[0].code, out[0].field) == (422, "invalid_card", "position")
    assert not isinstance(out[1], ApiError) and np.isfinite(list(out[1].probabilities.values())).all()


class _RoundTrips(Redis):
    """A real Redis client that counts its round trips (commands and pipelines sent)."""

    trips = 0

    def execute_command(self, *args, **options):
        type(self).trips += 1
        return super().execute_command(*args, **options)

    def pipeline(self, transaction=True, shard_hint=None):
        client = self

        class Counted(Pipeline):
            def execute(self, raise_on_error=True):
                type(client).trips += 1
                return super().execute(raise_on_error)

        return Counted(self.connection_pool, self.response_callbacks, transaction, shard_hint)


def test_a_batch_costs_two_round_trips_whatever_its_wells_and_reposts(redis_server, tmp_path):
    """The wells and the re-posted card ids are read together, the new records written together."""
    redis = _RoundTrips.from_url(redis_server.url)
    well = load_example("seed_well_01")
    for well_id in ("trips-a", "trips-b"):
        store.put_well(redis, well_id, well)
    r = simulate_conditions(well, ["normal", "gas_lock", "rod_parting"], 0.6, points=200)
    cards = [CardIn(position=x.tolist(), load=f.tolist(), card_id=f"c{k}") for k, (x, f) in
             enumerate(zip(r.position, r.load))]
    settings = Settings(redis_url=redis_server.url, model_dir=tmp_path)
    registry, metrics = ModelRegistry(tmp_path, FLEET_DIR), Metrics(FastAPI())
    now = datetime.now(timezone.utc)
    first = [SubmittedCard("trips-a", cards[0], 0.0, now), SubmittedCard("trips-b", cards[1], 0.0, now)]
    _RoundTrips.trips = 0
    assert all(r["stored"] for r in diagnose_submitted(redis, registry, settings, metrics, first))
    assert _RoundTrips.trips == 2
    again = first + [SubmittedCard("trips-a", cards[2], 0.0, now), SubmittedCard("no-such-well", cards[2], 0.0, now)]
    _RoundTrips.trips = 0
    results = diagnose_submitted(redis, registry, settings, metrics, again)
    assert [r["stored"] for r in results[:3]] == [False, False, True] and isinstance(results[3], NotFound)
    assert _RoundTrips.trips == 2


def test_a_put_by_another_process_applies_to_the_next_card(redis_server, tmp_path):
    """No well cache: every batch reads its wells with the re-posted card ids, in the one round
    trip it makes before storing its records (two in all), so a PUT by another API process
    applies to the very next card."""
    redis = _RoundTrips.from_url(redis_server.url)
    well = load_example("seed_well_01")
    store.put_well(redis, "uncached-a", well)
    store.put_well(redis, "uncached-b", well)
    r = simulate_conditions(well, ["normal"], 0.6, points=200)
    card = CardIn(position=r.position[0].tolist(), load=r.load[0].tolist())
    settings = Settings(redis_url=redis_server.url, model_dir=tmp_path)
    registry, metrics = ModelRegistry(tmp_path, FLEET_DIR), Metrics(FastAPI())
    now = datetime.now(timezone.utc)

    def post(*well_ids):
        _RoundTrips.trips = 0
        results = diagnose_submitted(redis, registry, settings, metrics, [SubmittedCard(w, card, 0.0, now) for w in well_ids])
        return results, _RoundTrips.trips

    assert post("uncached-a", "uncached-b")[1] == 2  # the wells read, the records written
    deeper = well_from_dict({**well_to_dict(well), "stroke_length_m": 2 * well.stroke_length})
    store.put_well(redis, "uncached-b", deeper)  # another API process's PUT
    results, trips = post("uncached-a", "uncached-b")
    assert trips == 2 and "stroke_mismatch" not in results[0]["quality"] and "stroke_mismatch" in results[1]["quality"]
    assert isinstance(post("uncached-none")[0][0], NotFound)
    store.put_well(redis, "uncached-none", well)
    assert post("uncached-none")[0][0]["stored"]


def test_a_put_applies_at_once_to_cards_over_http(http, trained, redis_server):
    """A well replaced in Redis by another API process (here: written directly) is the one the
    next card posted over HTTP is checked against (with the well cache it took WELL_CACHE_S)."""
    well, _, _ = trained
    card = measured_cards(well, ["normal"])[0]
    data = json.loads(WELL_01)
    assert http.put("/v1/wells/diag-elsewhere", json=data).status_code in (200, 201)
    assert "stroke_mismatch" not in http.post("/v1/wells/diag-elsewhere/cards", json=card).json()["quality"]
    store.put_well(redis_server.client(), "diag-elsewhere",
                   well_from_dict({**data, "stroke_length_m": 2 * data["stroke_length_m"]}))
    assert "stroke_mismatch" in http.post("/v1/wells/diag-elsewhere/cards", json=card).json()["quality"]


FIELD = Path(__file__).resolve().parents[2] / "data" / "field"


def test_intake_puts_real_card_streams_right():
    """check_cards, as SCADA posts cards: padded, reversed and sign-inverted cards are put right
    (the cards it hands on to be stored are the strokes as they happened, which the history, the
    production inversion and the calibration read), cards in the wrong unit or offset against
    their well flagged; a field card padded with (0, 0) and the US well's card stored backwards,
    of no registered well, too."""
    well = load_example("seed_well_01")
    r = simulate_conditions(well, ["normal"], 0.6, points=200)
    x, f = r.position[0], r.load[0]
    field = [json.loads(line) for line in (FIELD / "oilfield_cards_dev.jsonl").read_text().splitlines()]
    padded = next(c for c in field if c["label"] == "PUMP_DOWN_BANG")
    us = json.loads((FIELD / "well_6679658.json").read_text())["cardData"]
    cards = {
        "normal": CardIn(position=x.tolist(), load=f.tolist()),
        "padded": CardIn(position=[*x, *[0.0] * 50], load=[*f, *[0.0] * 50]),
        "reversed": CardIn(position=x[::-1].tolist(), load=f[::-1].tolist()),
        "position_inverted": CardIn(position=(-x).tolist(), load=f.tolist()),
        "load_scale_suspected": CardIn(position=x.tolist(), load=(f / 1e3).tolist()),  # kN sent as N
        "load_offset_suspected": CardIn(position=x.tolist(), load=(f + 300e3).tolist()),
    }
    posted = [*cards.values(), CardIn(position=padded["position_m"], load=padded["load_kn"], load_unit="kN"),
              CardIn(position=us["Position"], position_unit="in", load=us["Load"], load_unit="lbf")]
    now = datetime.now(timezone.utc)
    checked, errors = check_cards(posted, ["w1"] * len(cards) + [None, None], {"w1": well}, [now] * len(posted))
    assert errors == [None] * len(posted)
    assert dict(zip(cards, checked.quality)) == {name: [] if name == "normal" else [name] for name in cards}
    assert checked.quality[-2:] == [["padded"], ["reversed"]]
    for k in (1, 2, 3):  # as stored
        position, load, _ = checked.measured.card(k)
        assert np.array_equal(position, x) and np.array_equal(load, f)
    assert np.allclose(checked.load[1:4], checked.load[0]) and checked.measured.lengths[-2] == 200


def test_an_abstaining_answer_keeps_the_answer_it_abstained_from(tmp_path):
    """Each answer carries its likeliest answer (a group of alike conditions counting as one):
    the condition itself when sure, and what the production inversion fits when uncertain."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    r = simulate_conditions(load_example("seed_well_01"), ["normal", "gas_influence", "rod_parting"], 0.6, points=200)
    cards = _Cards(r.position, r.load)
    sure = classify([fleet] * 3, cards, min_probability=0.0, ood_scale=1e9)
    unsure = classify([fleet] * 3, cards, min_probability=1.01)
    assert all(a.likeliest == a.condition for a in sure)
    assert [a.condition for a in unsure] == [UNCERTAIN] * 3
    assert [a.likeliest for a in unsure] == [a.condition for a in sure]


def test_an_answer_for_conditions_the_card_does_not_tell_apart_names_them(tmp_path):
    """The fleet model answers a card that is surely one of a group of alike conditions
    (rodpump.conditions.SHAPE_ALIKE) with the group's likeliest member, and says so: ``one_of``
    lists the group. An answer outside every group, and an abstention, list none."""
    fleet = ModelRegistry(tmp_path, FLEET_DIR).fleet()
    ids = ["gas_influence", "insufficient_liquid", "rod_parting", "tubing_leak", "normal", "top_pump_bump"]
    r = simulate_conditions(load_example("seed_well_01"), ids, 0.6, points=200)
    cards = _Cards(r.position, r.load)
    answers = classify([fleet] * len(ids), cards, min_probability=0.0, ood_scale=1e9)
    for answer in answers:
        group = next((list(g) for g in SHAPE_ALIKE if answer.condition in g), [])
        assert answer.one_of == group, answer
        if group:  # sure of the group as a whole, however it splits
            assert sum(answer.probabilities[c] for c in group) >= max(answer.probabilities.values())
    assert {answers[0].condition, answers[1].condition} <= set(INCOMPLETE_FILLAGE)
    assert all(a.one_of == [] for a in classify([fleet] * len(ids), cards, min_probability=1.01))


def test_a_record_stored_before_answers_named_their_group_answers_none():
    old = {"card_id": "c-1", "condition": "rod_parting", "likeliest": "rod_parting", "card": {}, "card_digest": "x"}
    assert public(old, stored=True) == {"card_id": "c-1", "condition": "rod_parting", "one_of": [], "stored": True}


def test_a_card_plots_caption_names_the_group_its_answer_stands_for():
    pound = "insufficient liquid supply (fluid pound)"
    probabilities = {c: 0.0 for c in CONDITION_IDS} | {"gas_influence": 0.3, "insufficient_liquid": 0.35, "normal": 0.2}
    group = {"condition": "insufficient_liquid", "condition_name": pound, "likeliest": "insufficient_liquid",
             "one_of": list(INCOMPLETE_FILLAGE), "probabilities": probabilities, "candidates": [], "model": "fleet"}
    assert diagnosis_caption(group) == f"one of gas influence, {pound} (65% together, model fleet)"
    alone = f"{pound} (35%, model fleet)"
    assert diagnosis_caption(group | {"one_of": []}) == alone
    assert diagnosis_caption({k: v for k, v in group.items() if k != "one_of"}) == alone  # stored before it


@pytest.mark.parametrize(("record", "fitted"), [
    ({"condition": "gas_influence", "likeliest": "gas_influence", "candidates": []}, "gas_influence"),
    # split over gas and a pound, under a single condition likelier than either
    ({"condition": UNCERTAIN, "likeliest": "insufficient_liquid",
      "candidates": [{"condition": "normal", "probability": 0.3}]}, "insufficient_liquid"),
    # stored before answers kept their likeliest: the top candidate
    ({"condition": UNCERTAIN, "candidates": [{"condition": "normal", "probability": 0.3}]}, "normal"),
])
def test_the_inversion_fits_the_answer_a_card_abstained_from(record, fitted):
    assert diagnosed_condition(record) == fitted
