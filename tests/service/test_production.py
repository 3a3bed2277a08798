"""Production-rate inversion through the real queue, and the card analysis in every answer."""

import re
from datetime import datetime, timedelta, timezone

import pytest

from service.diagnosis import PREPARED_POINTS

from .conftest import WELL_ID, measured_cards, poll_job


def test_every_diagnosis_carries_the_card_analysis(http, trained):
    well, _, _ = trained
    body = http.post(f"/v1/wells/{WELL_ID}/cards", json=measured_cards(well, ["insufficient_liquid"], 0.5)[0]).json()
    a = body["analysis"]
    assert a["static_load_min_n"] == pytest.approx(well.buoyant_rod_weight, rel=1e-3)
    assert a["static_load_max_n"] == pytest.approx(well.buoyant_rod_weight + well.fluid_load, rel=1e-3)
    assert a["polished_rod_load_max_n"] > a["polished_rod_load_min_n"]
    assert 0.3 < a["pump_fillage"] < 0.85
    assert a["effective_plunger_stroke_m"] < a["gross_plunger_stroke_m"] < well.stroke_length
    assert a["liquid_rate_estimate_m3_per_day"] < a["theoretical_displacement_m3_per_day"]


def test_the_card_view_shows_the_analysis_of_the_answer(http, trained):
    """The card's detail view gives the quantities its answer gave (from the card as prepared for
    the diagnosis), not ones recomputed another way from the card as stored."""
    well, _, _ = trained
    card = {**measured_cards(well, ["insufficient_liquid"], 0.5, seed=5)[0], "card_id": "analysis-same"}
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()["analysis"]
    detail = http.get(f"/v1/wells/{WELL_ID}/cards/analysis-same").json()["analysis"]
    assert {k: detail[k] for k in answer} == answer
    assert len(detail["downhole_card"]["position_m"]) == PREPARED_POINTS


def test_quantify_runs_the_inversion_and_the_card_shows_it(http, trained):
    well, _, _ = trained
    card = {**measured_cards(well, ["normal"], 0.5, seed=11)[0], "card_id": "prod-normal"}
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", params={"quantify": "true"}, json=card).json()
    assert answer["condition"] == "normal" and re.fullmatch(r"[0-9a-f]{32}", answer["production_job_id"])  # as every id
    # a retry, or asking again, while it runs or once it is done: the same job, no second inversion
    retried = http.post(f"/v1/wells/{WELL_ID}/cards", params={"quantify": "true"}, json=card).json()
    assert retried["stored"] is False and retried["production_job_id"] == answer["production_job_id"]
    job = poll_job(http, answer["production_job_id"], 120)
    again = http.post(f"/v1/wells/{WELL_ID}/cards/prod-normal/production")
    assert again.status_code == 202 and again.json()["job_id"] == answer["production_job_id"]
    assert job["status"] == "finished", job
    result = job["result"]
    full_pump = 1440 * well.strokes_per_minute * well.pump.plunger_area * answer["analysis"]["gross_plunger_stroke_m"]
    assert result["liquid_rate_m3_per_day"] == pytest.approx(full_pump, rel=0.05)
    assert result["liquid_rate_bbl_per_day"] == pytest.approx(result["liquid_rate_m3_per_day"] / 0.158987, rel=1e-4)
    assert result["fit_error"] < 0.02
    assert len(result["best_fit_card"]["load_n"]) == 200
    # no sample times, no pumping hours registered: the well's stroke rate and 24 h, each said so
    assert result["stroke_period_source"] == "registered"
    assert result["stroke_period_s"] == pytest.approx(60 / well.strokes_per_minute)
    assert result["pumping_hours_source"] == "default" and result["pumping_hours_per_day"] == 24.0
    assert result["daily_liquid_rate_m3_per_day"] == result["liquid_rate_24h_m3_per_day"] == result["liquid_rate_m3_per_day"]
    assert result["daily_liquid_rate_bbl_per_day"] == pytest.approx(result["liquid_rate_bbl_per_day"])
    assert 0.9 <= result["load_gain"] <= 1.1 and abs(result["load_offset_n"]) < 0.05 * answer["analysis"]["static_load_max_n"]
    detail = http.get(f"/v1/wells/{WELL_ID}/cards/prod-normal").json()
    assert detail["production"]["status"] == "finished"
    assert detail["production"]["result"]["liquid_rate_m3_per_day"] == result["liquid_rate_m3_per_day"]
    assert len(detail["analysis"]["downhole_card"]["load_n"]) == PREPARED_POINTS
    plot = http.get(f"/v1/wells/{WELL_ID}/cards/prod-normal/plot.png")
    assert plot.status_code == 200 and plot.content[:4] == b"\x89PNG"


def test_a_pump_that_tags_its_stop_is_quantified_as_the_pump_it_is(http, trained):
    """A bottom pump bump still fills and delivers: its inversion fits the overtravel and answers
    about the full pump's rate, not 422."""
    well, _, _ = trained
    card = {**measured_cards(well, ["bottom_pump_bump"], 0.5, seed=11)[0], "card_id": "prod-tag"}
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", params={"quantify": "true"}, json=card).json()
    assert answer["condition"] == "bottom_pump_bump" and answer["production_job_id"], answer
    job = poll_job(http, answer["production_job_id"], 120)
    assert job["status"] == "finished", job
    result = job["result"]
    assert result["condition"] == "bottom_pump_bump" and result["parameter"] == "bottom_overtravel"
    full_pump = 1440 * well.strokes_per_minute * well.pump.plunger_area * answer["analysis"]["gross_plunger_stroke_m"]
    assert result["liquid_rate_m3_per_day"] == pytest.approx(full_pump, rel=0.1)
    assert result["fit_error"] < 0.03


def test_no_production_conditions_return_zero_without_a_search(http, trained):
    well, _, _ = trained
    card = {**measured_cards(well, ["rod_parting"], 0.5)[0], "card_id": "prod-parted"}
    assert http.post(f"/v1/wells/{WELL_ID}/cards", json=card).json()["condition"] == "rod_parting"
    accepted = http.post(f"/v1/wells/{WELL_ID}/cards/prod-parted/production")
    assert accepted.status_code == 202
    job = poll_job(http, accepted.json()["job_id"], 60)
    assert job["result"]["liquid_rate_m3_per_day"] == 0.0
    assert job["result"]["simulations"] == 0 and "rod parting" in job["result"]["reason"]


def test_production_of_unknown_cards(http, trained):
    assert http.post(f"/v1/wells/{WELL_ID}/cards/nope/production").status_code == 404
    assert http.post("/v1/wells/no-well/cards/nope/production").status_code == 404


def test_conditions_the_inversion_does_not_cover_are_refused_at_once(http, trained):
    """Plunger out of barrel and heavy oil: 422 not_invertible, no job queued (it could
    only fail, as often as it has retries), from /production and from the intake's quantify."""
    well, _, _ = trained
    cards = measured_cards(well, ["plunger_out_of_barrel", "heavy_oil"], 0.6, seed=4)
    answer = http.post(f"/v1/wells/{WELL_ID}/cards", json={**cards[0], "card_id": "prod-out"}).json()
    assert answer["condition"] == "plunger_out_of_barrel"
    refused = http.post(f"/v1/wells/{WELL_ID}/cards/prod-out/production")
    assert refused.status_code == 422, refused.text
    assert refused.json()["error"]["code"] == "not_invertible"
    assert "plunger_out_of_barrel" in refused.json()["error"]["message"]
    quantified = http.post(f"/v1/wells/{WELL_ID}/cards", params={"quantify": "true"},
                           json={**cards[1], "card_id": "prod-heavy"})
    assert quantified.status_code == 422, quantified.text
    assert quantified.json()["error"] | {"message": ""} == {"code": "not_invertible", "message": "", "field": "quantify"}
    for card_id in ("prod-out", "prod-heavy"):  # diagnosed and stored, with no production job
        detail = http.get(f"/v1/wells/{WELL_ID}/cards/{card_id}").json()
        assert detail["production"] is None and "production_job_id" not in detail


def test_the_daily_rate_counts_the_hours_the_card_stream_shows(http, trained):
    """A well that gives no pumping hours, whose controller posted a card every 10 minutes of a
    day but for a 4 h stop: its daily rate is over the 20 h its stream shows."""
    well, _, _ = trained
    card = measured_cards(well, ["normal"], 0.5, seed=11)[0]
    start = datetime(2026, 3, 1, tzinfo=timezone.utc)
    minutes = [m for m in range(0, 24 * 60, 10) if not 6 * 60 <= m < 10 * 60]
    batch = [{**card, "well_id": WELL_ID, "card_id": f"stream-{m}",
              "measured_at": (start + timedelta(minutes=m)).isoformat().replace("+00:00", "Z")} for m in minutes]
    posted = http.post("/v1/cards:batch", json={"cards": batch})
    assert posted.status_code == 200 and posted.json()["failed"] == 0, posted.text
    last = f"stream-{minutes[-1]}"
    assert http.get(f"/v1/wells/{WELL_ID}/cards/{last}").json()["condition"] == "normal"
    job = poll_job(http, http.post(f"/v1/wells/{WELL_ID}/cards/{last}/production").json()["job_id"], 120)
    assert job["status"] == "finished", job
    result = job["result"]
    assert result["pumping_hours_source"] == "cards"
    assert result["pumping_hours_per_day"] == pytest.approx(20.0, abs=0.05)
    assert result["daily_liquid_rate_m3_per_day"] == pytest.approx(result["liquid_rate_24h_m3_per_day"] * 20 / 24,
                                                                   rel=0.005)
