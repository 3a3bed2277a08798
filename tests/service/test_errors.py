"""Bad input gets the documented status and a JSON error naming the field, never a 500; and a
rejected request leaves what was stored untouched."""

import gzip
import json

import pytest

from rodpump.wells import well_from_dict

from .conftest import WELL_01, measured_cards

GOOD = json.loads(WELL_01)


def well_with(change):
    data = json.loads(WELL_01)
    change(data)
    return data


def assert_error(response, status, field=None, code=None):
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"error"}
    error = body["error"]
    assert error["message"] and "Traceback" not in error["message"]
    if field is not None:
        assert error.get("field") == field, error
        assert field in error["message"] or field == "body"
    if code is not None:
        assert error["code"] == code


BAD_WELLS = [
    ("rod string too short", lambda d: d["rod_string"][1].update(length_m=100), "rod_string"),
    ("unknown material", lambda d: d["rod_string"][0].update(material="wood"), "rod_string[0].material"),
    ("negative diameter", lambda d: d["rod_string"][0].update(diameter_mm=-1), "rod_string[0].diameter_mm"),
    ("absurd diameter", lambda d: d["rod_string"][0].update(diameter_mm=900), "rod_string[0].diameter_mm"),
    ("zero plunger", lambda d: d["pump"].update(plunger_diameter_mm=0), "pump.plunger_diameter_mm"),
    ("absurd depth", lambda d: (d["pump"].update(depth_m=99999)), "pump.depth_m"),
    ("string for a number", lambda d: d.update(strokes_per_minute="fast"), "strokes_per_minute"),
    ("boolean for a number", lambda d: d.update(stroke_length_m=True), "stroke_length_m"),
    ("missing stroke", lambda d: d.pop("stroke_length_m"), "stroke_length"),
    ("unknown unit", lambda d: d.update(stroke_length_cubit=3), "stroke_length_cubit"),
    ("extra field", lambda d: d.update(colour="red"), "colour"),
    ("extra nested field", lambda d: d["pump"].update(brand="acme"), "pump.brand"),
    ("unknown unit type", lambda d: d["pumping_unit"].update(type="hydraulic"), "pumping_unit.type"),
    ("unknown designation", lambda d: d.update(pumping_unit={"type": "beam", "designation": "X-1"}),
     "pumping_unit.designation"),
    ("rod string not a list", lambda d: d.update(rod_string={"a": 1}), "rod_string"),
    ("missing pump", lambda d: d.pop("pump"), "pump"),
    ("submergence below pump", lambda d: d.update(submergence_m=3000), "submergence_m"),
    ("NaN-like huge speed", lambda d: d.update(strokes_per_minute=1e9), "strokes_per_minute"),
    ("negative damping", lambda d: d.update(damping=-0.1), "damping"),
    ("a name of a megabyte", lambda d: d.update(name="w" * 1_000_000), "name"),
]


@pytest.mark.parametrize("what, change, field", BAD_WELLS, ids=[b[0] for b in BAD_WELLS])
def test_bad_wells_are_refused_and_nothing_is_stored(http, what, change, field):
    well_id = "bad-" + what.replace(" ", "-")
    assert_error(http.put(f"/v1/wells/{well_id}", json=well_with(change)), 422, field, "invalid_well")
    assert_error(http.get(f"/v1/wells/{well_id}"), 404, code="not_found")


def test_a_bad_replacement_keeps_the_stored_well(http):
    assert http.put("/v1/wells/keep-me", json=GOOD).status_code in (200, 201)
    before = http.get("/v1/wells/keep-me").json()
    assert_error(http.put("/v1/wells/keep-me", json=well_with(lambda d: d.update(damping=-1))), 422, "damping")
    assert http.get("/v1/wells/keep-me").json() == before


def test_malformed_json(http):
    r = http.put("/v1/wells/x1", content=b'{"name": ', headers={"content-type": "application/json"})
    assert_error(r, 422, "body", "invalid_json")


@pytest.mark.parametrize("path, body", [
    ("/v1/wells/x1/models", b'{"seed": ' + b"9" * 5000 + b"}"),  # past Python's 4,300 digits of an int
    ("/v1/wells/x1", b"[" * 100_000 + b"]" * 100_000),  # deeper than the decoder recurses
])
def test_json_the_decoder_gives_up_on_is_malformed_json_too(http, path, body):
    method = "POST" if path.endswith("models") else "PUT"
    r = http.request(method, path, content=body, headers={"content-type": "application/json"})
    assert_error(r, 422, "body", "invalid_json")


def test_body_not_an_object(http):
    assert_error(http.put("/v1/wells/x2", json=[1, 2, 3]), 422, code="invalid_request")


def test_oversize_body(http):
    huge = b'{"name": "' + b"x" * (9 * 1024 * 1024) + b'"}'
    assert_error(http.put("/v1/wells/x3", content=huge, headers={"content-type": "application/json"}), 413,
                 code="body_too_large")


def test_a_compressed_body_is_refused_by_its_encoding(http):
    """A gzip body is not read as JSON that fails to parse: 415, saying to send it uncompressed."""
    gzipped = gzip.compress(json.dumps(GOOD).encode())
    answer = http.put("/v1/wells/x4", content=gzipped,
                      headers={"content-type": "application/json", "content-encoding": "gzip"})
    assert_error(answer, 415, "body", "unsupported_media_type")
    assert "uncompressed" in answer.json()["error"]["message"]
    assert_error(http.get("/v1/wells/x4"), 404, code="not_found")


def test_oversize_chunked_body(http):
    def chunks():
        for _ in range(10):
            yield b"x" * (1024 * 1024)

    r = http.put("/v1/wells/x4", content=chunks(), headers={"content-type": "application/json"})
    assert_error(r, 413, code="body_too_large")


def test_bad_well_id(http):
    assert_error(http.put("/v1/wells/bad id!", json=GOOD), 422, "well_id", "invalid_request")


def test_unknown_ids(http):
    assert_error(http.get("/v1/wells/no-such-well"), 404, code="not_found")
    assert_error(http.get("/v1/jobs/0000-no-such-job"), 404, code="not_found")
    assert_error(http.post("/v1/wells/no-such-well/simulations", json={}), 404, code="not_found")
    assert_error(http.get("/v1/nothing-here"), 404)


def test_wrong_method(http):
    wrong = http.delete("/healthz")
    assert_error(wrong, 405, code="method_not_allowed")
    assert "GET" in {m.strip() for m in wrong.headers["allow"].split(",")}
    assert http.head("/healthz").status_code == 200


@pytest.mark.parametrize(
    "body, field",
    [
        ({"conditions": ["normal", "broken_pump"]}, "conditions[1]"),
        ({"conditions": []}, "conditions"),
        ({"cards_per_condition": 0}, "cards_per_condition"),
        ({"cards_per_condition": "many"}, "cards_per_condition"),
        ({"cards_per_condition": 100}, "cards_per_condition"),  # 16 x 100 cards > the job limit
        ({"severity": [0.8, 0.2]}, "severity"),
        ({"severity": [0, 2]}, "severity"),
        ({"points": 5}, "points"),
        ({"seed": -1}, "seed"),
        ({"speed": 3}, "speed"),
    ],
)
def test_bad_simulation_requests(http, body, field):
    assert http.put("/v1/wells/sim-bad", json=GOOD).status_code in (200, 201)
    assert_error(http.post("/v1/wells/sim-bad/simulations", json=body), 422, field)


def test_bad_paging(http):
    assert_error(http.get("/v1/wells", params={"limit": 0}), 422, "limit")
    assert_error(http.get("/v1/wells", params={"offset": "first"}), 422, "offset")


def test_bad_card_intake_parameters(http):
    card = {"position": [0.0, 1.0] * 30, "load": [1.0, 2.0] * 30}
    assert_error(http.post("/v1/wells/bad id!/cards", json=card), 422, "well_id", "invalid_request")
    assert_error(http.post("/v1/wells/x1/cards", params={"quantify": "maybe"}, json=card), 422, "quantify",
                 "invalid_request")


@pytest.mark.parametrize("path", ["/v1/wells", "/v1/wells/paged/cards"])
@pytest.mark.parametrize("offset", [9223372036854775807, 2**64, 10**9 + 1])
def test_offsets_beyond_any_range_are_422_not_500(http, path, offset):
    assert http.put("/v1/wells/paged", json=GOOD).status_code in (200, 201)
    assert_error(http.get(path, params={"offset": offset}), 422, "offset", "invalid_request")
    assert http.get(path, params={"offset": 10**9}).json()["items"] == []  # the largest offset: an empty page


@pytest.mark.parametrize("job_id", [".", "..", "a.b", "*", "job*", "a%00b", "caf%C3%A9", "%E2%9C%93", "a:b", "a%20b"])
def test_job_ids_outside_rqs_alphabet_are_refused_not_500(http, job_id):
    r = http.get(f"/v1/jobs/{job_id}")
    assert r.status_code in (404, 422), r.text
    assert_error(r, r.status_code)


def test_a_beam_unit_given_with_the_letter_k_keeps_working(http):
    """API 11E's A, C, I, K, P, R form (no H, G): stored so that it reads back, trains, simulates."""
    well = well_with(lambda d: d.update(pumping_unit={
        "type": "beam", "geometry_in": {"A": 155.0, "C": 111.06, "I": 111.02, "K": 175.55, "P": 132.01, "R": 42.01}}))
    created = http.put("/v1/wells/k-form", json=well)
    assert created.status_code in (200, 201), created.text
    read = http.get("/v1/wells/k-form")
    assert read.status_code == 200, read.text
    assert read.json()["well"]["pumping_unit"] == created.json()["well"]["pumping_unit"]
    assert read.json()["well"]["pumping_unit"]["geometry_m"]["K"] == pytest.approx(175.55 * 0.0254)
    assert http.get("/v1/wells").status_code == 200
    card = measured_cards(well_from_dict(read.json()["well"]), ["normal"])[0]
    answered = http.post("/v1/wells/k-form/cards", json=card)
    assert answered.status_code == 200, answered.text
    assert http.post("/v1/wells/k-form/simulations", json={"conditions": ["normal"]}).status_code == 202


def test_a_card_measured_more_than_a_day_ahead_of_the_server_is_refused(http):
    from datetime import datetime, timedelta, timezone

    assert http.put("/v1/wells/clock", json=GOOD).status_code in (200, 201)
    card = measured_cards(well_from_dict(http.get("/v1/wells/clock").json()["well"]), ["normal"])[0]
    now = datetime.now(timezone.utc)
    for ahead in (now + timedelta(days=1, minutes=5), (now + timedelta(days=3)).replace(tzinfo=None)):
        refused = http.post("/v1/wells/clock/cards", json={**card, "measured_at": ahead.isoformat()})
        assert_error(refused, 422, "measured_at", "invalid_request")
        assert "ahead of the server's clock" in refused.json()["error"]["message"]
    assert http.get("/v1/wells/clock/cards").json()["total"] == 0
    soon = http.post("/v1/wells/clock/cards", json={**card, "measured_at": (now + timedelta(hours=23)).isoformat()})
    assert soon.status_code == 200, soon.text  # a controller's clock a little ahead is still taken


def test_a_card_stamped_before_1970_is_refused_not_500(http):
    """A controller whose clock was never set stamps year 1 or 1900; in UTC, year 1 at +14:00 is
    before the calendar's first day. Refused as the field it is, and nothing stored."""
    assert http.put("/v1/wells/clock-unset", json=GOOD).status_code in (200, 201)
    card = measured_cards(well_from_dict(http.get("/v1/wells/clock-unset").json()["well"]), ["normal"])[0]
    for stamp in ("0001-01-01T00:00:00+14:00", "0001-01-01T00:00:00Z", "1900-01-01T00:00:00", "1969-12-31T23:59:59Z"):
        refused = http.post("/v1/wells/clock-unset/cards", json={**card, "measured_at": stamp})
        assert_error(refused, 422, "measured_at", "invalid_request")
        assert "before 1970" in refused.json()["error"]["message"]
        batch = http.post("/v1/cards:batch", json={"cards": [{"well_id": "clock-unset", **card, "measured_at": stamp}]})
        assert batch.status_code == 200 and batch.json()["results"][0]["error"]["field"] == "cards[0].measured_at"
    assert http.get("/v1/wells/clock-unset/cards").json()["total"] == 0
    taken = http.post("/v1/wells/clock-unset/cards", json={**card, "measured_at": "1970-01-01T00:00:00Z"})
    assert taken.status_code == 200 and taken.json()["measured_at"] == "1970-01-01T00:00:00.000Z"


def test_a_card_with_a_spike_or_an_absurd_stroke_is_refused_by_its_sample(http):
    """A spike at a card's end left it without a downstroke: its answer's probabilities were NaN,
    stored, and its plot a 500. A position a thousand times too wide was taken and its stored card
    could not be read back. Both are refused, naming the field; nothing is stored."""
    assert http.put("/v1/wells/spiked", json=GOOD).status_code in (200, 201)
    card = measured_cards(well_from_dict(http.get("/v1/wells/spiked").json()["well"]), ["normal"])[0]
    top = max(card["position"])
    for k in (0, len(card["position"]) - 1):
        spiked = {**card, "position": [top + 0.01 if i == k else x for i, x in enumerate(card["position"])]}
        assert_error(http.post("/v1/wells/spiked/cards", json=spiked), 422, f"position[{k}]", "invalid_card")
        assert_error(http.post("/v1/diagnose", json=spiked), 422, f"position[{k}]", "invalid_card")
    wide = {**card, "position": [x * 1e304 for x in card["position"]]}
    refused = http.post("/v1/wells/spiked/cards", json=wide)
    assert_error(refused, 422, "position", "invalid_card")
    assert "check the position unit" in refused.json()["error"]["message"]
    assert http.get("/v1/wells/spiked/cards").json()["total"] == 0


def test_a_wrongly_typed_batch_item_fails_alone(http):
    from datetime import datetime, timedelta, timezone

    assert http.put("/v1/wells/batch-typed", json=GOOD).status_code in (200, 201)
    card = measured_cards(well_from_dict(http.get("/v1/wells/batch-typed").json()["well"]), ["normal"])[0]
    ahead = (datetime.now(timezone.utc) + timedelta(days=2)).isoformat()
    items = [{"well_id": "batch-typed", **card},
             {"well_id": "batch-typed", **card, "position": ["high"] + card["position"][1:]},
             {"well_id": "batch-typed", **card, "measured_at": ahead},
             {"well_id": 42, **card},
             "not a card",
             {"well_id": "batch-typed", **card, "load_unit": "tons"},
             {"well_id": "batch-typed", **card}]
    r = http.post("/v1/cards:batch", json={"cards": items})
    assert r.status_code == 200, r.text
    body = r.json()
    assert (body["diagnosed"], body["failed"]) == (2, 5)
    results = body["results"]
    assert [x["index"] for x in results] == list(range(7))
    assert "condition" in results[0] and "condition" in results[6]
    fields = [x.get("error", {}).get("field") for x in results]
    assert fields == [None, "cards[1].position[0]", "cards[2].measured_at", "cards[3].well_id", "cards[4]",
                      "cards[5].load_unit", None]
    assert all(x["error"]["code"] == "invalid_request" for x in results[1:6])
    assert [x["well_id"] for x in results] == ["batch-typed"] * 3 + [None, None, "batch-typed", "batch-typed"]


def test_a_batch_item_with_nan_fails_alone_beside_a_wrongly_typed_one(http):
    """JSON has no NaN, but controllers write it, and pydantic's parser reads it: where another item
    is wrongly typed and each item is parsed on its own, the items with NaN, Infinity or 1e400 are
    refused as the numbers they are, naming their sample, and the good card is still diagnosed."""
    assert http.put("/v1/wells/batch-nan", json=GOOD).status_code in (200, 201)
    card = measured_cards(well_from_dict(http.get("/v1/wells/batch-nan").json()["well"]), ["normal"])[0]
    numbers = lambda values: "[" + ",".join(map(repr, values)) + "]"  # noqa: E731
    item = lambda position, load, extra="": (  # noqa: E731
        f'{{"well_id":"batch-nan","position":{position},"load":{load}{extra}}}')
    good = numbers(card["position"]), numbers(card["load"])
    items = [item(good[0], "[NaN" + good[1][good[1].index(","):]),
             item('["x"' + good[0][good[0].index(","):], good[1]),
             item(good[0], "[Infinity" + good[1][good[1].index(","):]),
             item(good[0], "[1e400" + good[1][good[1].index(","):]),
             item(*good, ',"card_id":"b-good"')]
    r = http.post("/v1/cards:batch", content='{"cards":[' + ",".join(items) + "]}",
                  headers={"content-type": "application/json"})
    assert r.status_code == 200, r.text
    results = r.json()["results"]
    assert [x.get("error", {}).get("field") for x in results] == [
        "cards[0].load[0]", "cards[1].position[0]", "cards[2].load[0]", "cards[3].load[0]", None]
    assert results[4]["card_id"] == "b-good" and "condition" in results[4]


@pytest.mark.parametrize("body, field", [({"cards": "many"}, "cards"), ({"cards": []}, "cards"),
                                         ({"cards": [{"well_id": "w", "position": [0, 1], "load": [1, 2]}], "extra": 1}, "extra"),
                                         ({}, "cards")])
def test_a_body_that_is_no_batch_is_still_refused_whole(http, body, field):
    assert_error(http.post("/v1/cards:batch", json=body), 422, field, "invalid_request")


def test_a_batch_over_max_batch_cards_is_413(http):
    card = {"well_id": "no-such-batch-well", "position": [0.0, 1.0] * 30, "load": [1.0, 2.0] * 30}
    assert_error(http.post("/v1/cards:batch", json={"cards": [card] * 5001}), 413, "cards", "too_many_cards")


def test_max_batch_cards_of_400_points_fit_the_batch_body_limit(http):
    """5,000 cards (MAX_BATCH_CARDS) of 400 points at 16 characters a number (comma included) fit
    the batch's body limit (here of a well that is not registered: each item answers 404 at once)."""
    position = ",".join(["1.2345678901234"] * 400)
    load = ",".join(["12345.678901234"] * 400)
    card = f'{{"well_id":"no-such-batch-well","position":[{position}],"load":[{load}]}}'
    body = ('{"cards":[' + ",".join([card] * 5000) + "]}").encode()
    assert len(body) > 64 * 10**6
    r = http.post("/v1/cards:batch", content=body, headers={"content-type": "application/json"}, timeout=300)
    assert r.status_code == 200, r.text[:300]
    assert r.json()["failed"] == 5000 and r.json()["results"][-1]["error"]["code"] == "not_found"
