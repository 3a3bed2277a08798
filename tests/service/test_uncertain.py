"""Calibrated answers and abstention over real HTTP (the session's API, Redis and worker, and an
API of its own with a calibrated fleet model trained here): a card unlike anything a model was
trained on is answered ``uncertain`` with its candidates, in the same shape as any answer, on
POST /v1/wells/{id}/cards, POST /v1/cards:batch and POST /v1/diagnose; clean simulated cards keep
their condition."""

import json
from datetime import datetime, timezone

import httpx
import numpy as np
import pytest

from modelstore import FLEET, ModelStore
from rodpump.conditions import CONDITION_IDS, SHAPE_ALIKE
from rodpump.confidence import UNCERTAIN, UNCERTAIN_NAME
from rodpump.dataset import simulated_card_set
from rodpump.features import card_features
from service.diagnosis import check_cards, classify
from service.registry import LoadedModel, ModelRegistry
from service.schemas import CardIn, Diagnosis
from tests.conftest import load_example
from worker.training import train_and_store

from .conftest import WELL_ID, ApiProcess, measured_cards

def far_card(well, points: int = 300) -> dict:
    """A card no pump makes: random loads between the well's static load lines over an ordinary
    stroke."""
    x = np.linspace(0, 2 * np.pi, points, endpoint=False)
    low, high = well.buoyant_rod_weight, well.buoyant_rod_weight + well.fluid_load
    load = np.random.default_rng(7).uniform(low, high, points)
    return {"position": (well.stroke_length * (1 - np.cos(x)) / 2).round(4).tolist(), "load": load.round(1).tolist()}


def assert_answer_shape(body: dict) -> None:
    """Every answer, uncertain or not: all 16 calibrated probabilities, the three likeliest
    conditions among them (likeliest first) and an out-of-distribution score."""
    assert set(body["probabilities"]) == set(CONDITION_IDS)
    assert sum(body["probabilities"].values()) == pytest.approx(1.0, abs=1e-3)
    candidates = body["candidates"]
    assert len(candidates) == 3 and [c["probability"] for c in candidates] == \
        sorted((c["probability"] for c in candidates), reverse=True)
    assert all(body["probabilities"][c["condition"]] == c["probability"] for c in candidates)
    assert candidates[0]["probability"] == max(body["probabilities"].values())
    assert "ood_score" in body
    # nothing the OpenAPI document does not say (a batch's answers carry their index too)
    assert set(body) <= set(Diagnosis.model_fields) | ({"index"} if "index" in body else set())
    if body["condition"] == UNCERTAIN:
        assert body["condition_name"] == UNCERTAIN_NAME
        assert body["one_of"] == []
    elif body["one_of"]:
        # one answer for a group of alike conditions, its likeliest member (rodpump.confidence.answered)
        assert body["condition"] in body["one_of"] and tuple(body["one_of"]) in SHAPE_ALIKE
        assert sum(body["probabilities"][c] for c in body["one_of"]) >= candidates[0]["probability"]
    else:
        assert body["condition"] == candidates[0]["condition"]


def _samples(http):
    from prometheus_client.parser import text_string_to_metric_families  # noqa: PLC0415

    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(http.get("/metrics").text) for s in family.samples}


def test_a_card_unlike_any_trained_on_is_answered_uncertain(http, trained, model_dir):
    well, job, _ = trained
    meta = json.loads((model_dir / WELL_ID / job["result"]["version"] / "meta.json").read_text())
    threshold = meta["ood"]["threshold"]
    assert meta["probability_calibration"]["temperature"] == pytest.approx(job["result"]["temperature"])
    before = _samples(http)
    far = far_card(well)
    single = http.post(f"/v1/wells/{WELL_ID}/cards", json=far)
    assert single.status_code == 200, single.text
    body = single.json()
    assert body["condition"] == UNCERTAIN and body["ood_score"] > threshold
    assert_answer_shape(body)
    clean = measured_cards(well, ["rod_parting", "gas_lock"])
    batch = http.post("/v1/cards:batch", json={"cards": [{"well_id": WELL_ID, **card} for card in (*clean, far)]})
    assert batch.status_code == 200, batch.text
    results = batch.json()["results"]
    assert [r["condition"] for r in results] == ["rod_parting", "gas_lock", UNCERTAIN]
    for r in results:
        assert_answer_shape(r)
        assert set(r) == set(results[0])  # SCADA clients get one shape
    assert all(r["ood_score"] < threshold for r in results[:2]) and results[2]["ood_score"] > threshold
    # kept in the history as answered; its plot is titled with its top candidate
    detail = http.get(f"/v1/wells/{WELL_ID}/cards/{body['card_id']}").json()
    assert detail["condition"] == UNCERTAIN and detail["candidates"] == body["candidates"]
    assert "likeliest" not in detail  # the record's own, for the production job
    assert http.get(f"/v1/wells/{WELL_ID}/cards/{body['card_id']}/plot.png").status_code == 200
    after = _samples(http)
    key = ("rodpump_card_conditions_total", (("condition", UNCERTAIN), ("model", "well")))
    assert after.get(key, 0) - before.get(key, 0) == 2


@pytest.fixture(scope="module")
def fleet_api(redis_server, tmp_path_factory):
    """An API whose fleet model is a small calibrated one trained here on a seed well's cards
    (shape features, as the fleet's), with the default thresholds."""
    fleet = tmp_path_factory.mktemp("calibrated-fleet")
    well = load_example("seed_well_01")
    # 8 validation cards a condition at least: the threshold is their 99th percentile, which
    # on fewer is one outlying card's score
    sets = (simulated_card_set(well, 16, seed=2), simulated_card_set(well, 8, seed=9, spread=1.5))
    train_and_store(None, ModelStore(fleet), FLEET, feature_sets=("shape",), classifiers=("elm",), card_sets=sets)
    app = ApiProcess(redis_server.url, tmp_path_factory.mktemp("logs") / "api.log", tmp_path_factory.mktemp("models"),
                     FLEET_MODEL_DIR=str(fleet))
    yield app, ModelStore(fleet).active(FLEET).meta, well
    app.stop()


def test_the_fleet_path_abstains_on_a_far_card(fleet_api):
    app, meta, well = fleet_api
    threshold = meta["ood"]["threshold"]
    with httpx.Client(base_url=app.url, timeout=30) as http:
        clean = http.post("/v1/diagnose", json=measured_cards(well, ["pump_sticking"])[0]).json()
        far = http.post("/v1/diagnose", json=far_card(well)).json()
    for body in (clean, far):
        assert body["model"] == "fleet" and body["stored"] is False
        assert_answer_shape(body)
    assert clean["ood_score"] < threshold
    assert far["condition"] == UNCERTAIN and far["ood_score"] > threshold


def test_probabilities_are_calibrated_and_low_ones_abstain(trained, model_dir, tmp_path):
    """classify: the model's probabilities divided in log space by its temperature; a top
    probability under MIN_PROBABILITY abstains, as a score over the threshold times
    OOD_THRESHOLD_SCALE does; a model without calibration or distance in its meta (trained before
    them) is answered with its probabilities as they come and no score."""
    well, job, _ = trained
    model = ModelRegistry(model_dir, tmp_path / "no-fleet").active(WELL_ID)
    conditions = ["rod_parting", "gas_lock", "pump_sticking"]
    posted = [CardIn(**card) for card in measured_cards(well, conditions)]
    now = datetime.now(timezone.utc)
    cards, errors = check_cards(posted, ["w"] * 3, {"w": well}, [now] * 3)
    assert errors == [None] * 3
    answers = classify([model] * 3, cards, 0.4, 1.0)  # the default settings
    assert model.temperature == pytest.approx(job["result"]["temperature"])
    assert [a.condition for a in answers] == conditions
    assert all(a.ood_score < model.ood["threshold"] for a in answers)
    assert all(a.condition == UNCERTAIN for a in classify([model] * 3, cards, min_probability=1.01))
    assert all(a.condition == UNCERTAIN for a in classify([model] * 3, cards, ood_scale=1e-6))
    old = LoadedModel(model.name, model.version, {k: v for k, v in model.meta.items() if k not in ("probability_calibration", "ood")},
                      model.session)
    raw = classify([old] * 3, cards)
    assert all(a.ood_score is None for a in raw) and old.temperature == 1.0 and old.ood is None
    assert [a.condition for a in raw] == conditions  # a temperature moves no answer
    _, probabilities = old.predict(card_features(model.meta["feature_set"], cards.position, cards.load,
                                                 **{k: np.full(3, v) for k, v in model.meta["static_loads"].items()}))
    assert [a.probabilities for a in raw] == [dict(zip(CONDITION_IDS, p)) for p in np.round(
        probabilities.astype(float), 5).tolist()]  # as served before calibration existed
    if model.temperature != 1.0:
        assert raw[0].probabilities != answers[0].probabilities
    # a condition prior in the metadata (the fleet model's) reweights the calibrated probabilities
    # and the answer follows them: a tiny prior on the card's own condition moves it elsewhere
    prior = {c: 1.0 for c in CONDITION_IDS} | {"rod_parting": 1e-9}
    weighted = LoadedModel(model.name, model.version, model.meta | {"condition_prior": prior}, model.session)
    reweighted = classify([weighted] * 3, cards)
    assert reweighted[0].condition != "rod_parting" and reweighted[0].probabilities["rod_parting"] < 1e-3
    assert [a.condition for a in reweighted[1:]] == conditions[1:]
    assert sum(reweighted[0].probabilities.values()) == pytest.approx(1.0, abs=1e-4)


def test_a_card_that_does_not_fit_its_well_is_answered_uncertain(trained, model_dir, tmp_path):
    """A card whose loads sit 80 kN below its well's, or whose position is in mm sent as m, is
    read by the model against static loads and a stroke it does not have: it is flagged, and
    answered uncertain with its candidates however sure the model's probabilities are."""
    well, _, _ = trained
    model = ModelRegistry(model_dir, tmp_path / "no-fleet").active(WELL_ID)
    card = measured_cards(well, ["normal"])[0]
    x, f = np.asarray(card["position"]), np.asarray(card["load"])
    posted = [CardIn(**card), CardIn(**card | {"load": (f - 80e3).tolist()}),
              CardIn(**card | {"position": (x * 1e-3).tolist()})]
    now = datetime.now(timezone.utc)
    cards, errors = check_cards(posted, ["w"] * 3, {"w": well}, [now] * 3)
    assert errors == [None] * 3
    assert cards.quality[0] == [] and "load_offset_suspected" in cards.quality[1] and "stroke_mismatch" in cards.quality[2]
    answers = classify([model] * 3, cards, 0.4, 1.0)
    assert answers[0].condition == "normal"
    assert [a.condition for a in answers[1:]] == [UNCERTAIN] * 2
    assert all(len(a.candidates) == 3 for a in answers)
