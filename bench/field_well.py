"""The real US well 6679658 through the whole service (issue 12's ``bench/field.py`` entry
``well_6679658``): register the example well, send its measured surface card as the vendor's file
stores it (reverse time order), train the well's model through the API (the training job
calibrates on the stored card), send the card again, and score the answer, the downhole card and
the production rate against the vendor's analysis and the well test. Prints one JSON object as
its last line.

    .venv/bin/python bench/field_well.py

``well_6679658_report(url)`` runs the same against a running stack (``bench/field.py`` imports
it); without ``url`` it starts its own (:mod:`bench._stack`).

- ``downhole_rms_share``: RMS difference between our downhole card (the card's detail view,
  computed at the registered well's damping) and the vendor's, as a share of the vendor's load
  range. Both hold the surface card's samples; ours is matched to the vendor's by the sample
  order (forward or reversed: the card we were sent is stored reversed) and cyclic shift that
  fit best (the shift found is reported; 0 means sample for sample).
- ``rate_m3_per_day``: the production inversion's rate (seed Eq. 29: 1440 N V_out, a day of
  pumping) times the well test's 20.15 pumping hours / 24, against the well test's liquid.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stack import ROOT, stack, wait_for_job  # noqa: E402

sys.path.insert(0, str(ROOT))
from rodpump.analysis import downhole_card  # noqa: E402
from rodpump.dataset import TRAINING_PER_CONDITION  # noqa: E402
from rodpump.inversion import invert  # noqa: E402
from rodpump.wells import INCH, UNITS, well_from_dict  # noqa: E402

BBL = 0.158987294928  # [m3]
LBF = UNITS["force"]["lbf"]  # [N]
WELL_ID = "well-6679658"
FIELD = ROOT / "data" / "field" / "well_6679658.json"
EXAMPLE = ROOT / "examples" / "wells" / "well_6679658.json"


def rms_share(ours: np.ndarray, vendor: np.ndarray) -> tuple[float, int, bool]:
    """(RMS of ours - vendor's over the vendor's load range [-], cyclic shift [samples], reversed)
    at the sample order and cyclic shift of ``ours`` (n,) that match ``vendor`` (n,) best [N]."""
    best = (np.inf, 0, False)
    for backwards in (False, True):
        candidate = ours[::-1] if backwards else ours
        for shift in range(candidate.size):
            share = float(np.sqrt(np.mean((np.roll(candidate, shift) - vendor) ** 2)) / np.ptp(vendor))
            if share < best[0]:
                best = (share, shift, backwards)
    return best


def _top3(answer: dict) -> list:
    if answer.get("candidates"):
        return [[c["condition"], round(c["probability"], 4)] for c in answer["candidates"][:3]]
    ranked = sorted(answer.get("probabilities", {}).items(), key=lambda kv: -kv[1])[:3]
    return [[k, round(v, 4)] for k, v in ranked]


def well_6679658_report(url: str | None = None, per_condition: int = TRAINING_PER_CONDITION, timeout_s: float = 1800.0,
                        model_dir: Path | None = None) -> dict:
    """Register, send, train, send again, and score well 6679658 through the HTTP API at ``url``
    (None: a stack of its own with two workers). Returns the issue's keys and a few more."""
    field = json.loads(FIELD.read_text())
    well_body = json.loads(EXAMPLE.read_text())
    card = {"position": field["cardData"]["Position"], "load": field["cardData"]["Load"],  # as stored: reversed
            "position_unit": "in", "load_unit": "lbf"}
    stamp = field["CardDetails"]["CardTimeStamp"] + "Z"
    vendor_load = np.array(field["downholeCard"]["Load"]) * LBF
    well_test_m3_per_day = (field["WellTestData"]["OilRate"] + field["WellTestData"]["WaterRate"]) * BBL
    pumping_hours = field["WellTestData"]["WellTestRuntime"]
    with ExitStack() as context:
        if url is None:
            if model_dir is None:
                model_dir = Path(context.enter_context(tempfile.TemporaryDirectory()))
            url = context.enter_context(stack(workers=2, model_dir=model_dir))
        http = context.enter_context(httpx.Client(base_url=url, timeout=60))
        http.delete(f"/v1/wells/{WELL_ID}")
        http.put(f"/v1/wells/{WELL_ID}", json=well_body).raise_for_status()
        before = http.post(f"/v1/wells/{WELL_ID}/cards", json=card | {"card_id": "6679658-a", "measured_at": stamp})
        first_training = None
        if before.status_code != 200:
            # no model can diagnose it yet (the fleet model outdated, say): a model at the registered
            # parameters first, so that the card is diagnosed and stored for the calibration
            first_training = wait_for_job(http, http.post(f"/v1/wells/{WELL_ID}/models", json={"per_condition": per_condition})
                                   .json()["job_id"], timeout_s)
            before = http.post(f"/v1/wells/{WELL_ID}/cards", json=card | {"card_id": "6679658-a2", "measured_at": stamp})
        before = before.json() | {"status_code": before.status_code}
        started = time.monotonic()
        job = wait_for_job(http, http.post(f"/v1/wells/{WELL_ID}/models", json={"per_condition": per_condition})
                    .json()["job_id"], timeout_s)
        training_s = time.monotonic() - started
        answer = http.post(f"/v1/wells/{WELL_ID}/cards",
                           json=card | {"card_id": "6679658-b", "measured_at": stamp}).json()
        detail = http.get(f"/v1/wells/{WELL_ID}/cards/{answer['card_id']}").json()
        asked = http.post(f"/v1/wells/{WELL_ID}/cards/{answer['card_id']}/production")
        # 422 not_invertible at once for a condition the inversion does not cover (heavy oil, say)
        production = wait_for_job(http, asked.json()["job_id"], timeout_s) if asked.status_code == 202 else {
            "status": f"refused ({asked.status_code})", "error": asked.json().get("error")}
        calibration = None  # the model's record of its calibration, where the store is ours to read
        if model_dir is not None and job.get("result"):
            meta = Path(model_dir) / WELL_ID / job["result"]["version"] / "meta.json"
            if meta.exists():
                calibration = json.loads(meta.read_text()).get("calibration")
    ours = np.array(detail["analysis"]["downhole_card"]["load_n"])
    share, shift, backwards = rms_share(ours, vendor_load)
    rate = ((production.get("result") or {}).get("liquid_rate_m3_per_day"))
    # the downhole card of the card in time order, locally, at the vendor's zero damping and our default
    well = well_from_dict(well_body)
    x = np.array(field["cardData"]["Position"])[::-1] * INCH
    f = np.array(field["cardData"]["Load"])[::-1] * LBF
    local = {f"nu_{nu:g}": round(rms_share(downhole_card(x - x.min(), f, well.with_changes(damping=nu)).load,
                                           vendor_load)[0], 4) for nu in (0.0, 0.005, 0.1)}
    # the inversion of the card in time order as a normal card, locally (the API's inverts the
    # diagnosed condition, and only those with a production inversion)
    normal = invert(well, x - x.min(), f, "normal")
    return {
        "condition": answer.get("condition"),
        "top3": _top3(answer),
        "fillage": (answer.get("analysis") or {}).get("pump_fillage"),
        "vendor_fillage": float(field["downholeCardAnalysis"]["Pump Fillage"].rstrip("%")) / 100,
        "downhole_rms_share": round(share, 4),
        "rate_m3_per_day": None if rate is None else round(rate * pumping_hours / 24.0, 3),
        "well_test_m3_per_day": round(well_test_m3_per_day, 3),
        "details": {
            "quality": answer.get("quality"),
            "model": answer.get("model"),
            "before_training": {"condition": before.get("condition"), "top3": _top3(before), "model": before.get("model"),
                                "status_code": before["status_code"], "error": before.get("error"),
                                "first_training": None if first_training is None else {
                                    "status": first_training["status"],
                                    "calibration_source": (first_training.get("result") or {}).get("calibration_source")}},
            "training": {"status": job["status"], "seconds": round(training_s, 1),
                         "calibration_source": (job.get("result") or {}).get("calibration_source"),
                         "validation_accuracy": (job.get("result") or {}).get("validation_accuracy"),
                         "error": job.get("error")},
            "calibration": None if calibration is None else {
                k: calibration.get(k) for k in ("strokes_per_minute", "strokes_per_minute_source", "damping",
                                                "card_difference", "pump_intake_pressure_pa", "card_fluid_load_n",
                                                "load_noise_share_of_fluid_load", "reversed_cards")},
            "downhole_alignment": {"shift_samples": shift, "reversed": backwards},
            "downhole_rms_share_local_time_order": local,
            "production": {"status": production["status"], "condition": (production.get("result") or {}).get("condition"),
                           "rate_24h_m3_per_day": rate, "pumping_hours": pumping_hours,
                           "error": production.get("error"),
                           "local_normal_inversion_m3_per_day": round(normal.liquid_rate * pumping_hours / 24.0, 3),
                           "local_normal_damping": well.damping * normal.value},
        },
    }


def main() -> None:
    print(json.dumps(well_6679658_report()))


if __name__ == "__main__":
    main()
