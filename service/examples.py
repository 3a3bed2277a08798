"""Request examples of the OpenAPI document (``/docs``, ``/redoc``). Each is a request the service
takes as it stands: tests/service/test_openapi.py posts every one and checks the documented status.

The card is the seed's well 1# (examples/wells/seed_well_01.json) with a fluid pound (severity
0.5), as the README's tour posts one, simulated by rodpump.solver at 100 points with 700 N of
stuffing-box friction, position rounded to mm and load to 10 N, in kN. A pound, not a normal
card: the fleet model, which answers the cards of a well with no model of its own, cannot tell
this well's normal card from heavy oil by its shape (about 0.41 each: the carbon-fibre string
rounds it), while its pound is plain, and the production inversion covers it.

``PRODUCTION_RESULT`` is a response's example (service.schemas.ProductionResult), not a request's.
"""

from __future__ import annotations

WELL_ID = "well-1"  # the path's example: the README's tour uses the same id

WELL = {
    "name": "1# DXX11X179",
    "pumping_unit": {"type": "belt", "sprocket_radius_m": 0.5},
    "stroke_length_m": 5.8,
    "strokes_per_minute": 2.1,
    "rod_string": [
        {"material": "carbon_fibre", "diameter_mm": 22, "length_m": 1100},
        {"material": "steel", "diameter_mm": 22, "length_m": 830},
    ],
    "pump": {"plunger_diameter_mm": 63, "depth_m": 1930},
    "tubing": {"inner_diameter_mm": 76, "outer_diameter_mm": 88.9, "anchored": True},
    "fluid": {"density_kg_m3": 950, "viscosity_mpa_s": 10, "water_cut": 0.85},
    "tubing_head_pressure_mpa": 0.6,
    "casing_pressure_mpa": 0.4,
    "submergence_m": 300,
}

WELL_FIELD_UNITS = {  # the same well as a US controller's configuration gives it
    "name": "1# DXX11X179 (field units)",
    "pumping_unit": {"type": "belt", "sprocket_radius_in": 19.685},
    "stroke_length_in": 228.35,
    "strokes_per_minute": 2.1,
    "rod_string": [
        {"material": "carbon_fibre", "diameter_in": 0.866, "length_ft": 3608.9},
        {"material": "steel", "diameter_in": 0.866, "length_ft": 2723.1},
    ],
    "pump": {"plunger_diameter_in": 2.48, "depth_ft": 6332.0},
    "tubing": {"inner_diameter_in": 2.992, "outer_diameter_in": 3.5, "anchored": True},
    "fluid": {"density_kg_m3": 950, "viscosity_mpa_s": 10, "water_cut": 0.85},
    "tubing_head_pressure_psi": 87.0,
    "casing_pressure_psi": 58.0,
    "submergence_ft": 984.0,
}

_POSITION_M = [
    0.0, 0.016, 0.064, 0.139, 0.238, 0.354, 0.479, 0.607, 0.734, 0.861, 0.989, 1.116, 1.244, 1.371, 1.498, 1.626,
    1.753, 1.881, 2.008, 2.136, 2.263, 2.39, 2.518, 2.645, 2.773, 2.9, 3.027, 3.155, 3.282, 3.41, 3.537, 3.664,
    3.792, 3.919, 4.047, 4.174, 4.302, 4.429, 4.556, 4.684, 4.811, 4.939, 5.066, 5.193, 5.321, 5.446, 5.562, 5.661,
    5.736, 5.784, 5.8, 5.784, 5.736, 5.661, 5.562, 5.446, 5.321, 5.193, 5.066, 4.939, 4.811, 4.684, 4.556, 4.429,
    4.302, 4.174, 4.047, 3.919, 3.792, 3.664, 3.537, 3.41, 3.282, 3.155, 3.027, 2.9, 2.773, 2.645, 2.518, 2.39,
    2.263, 2.136, 2.008, 1.881, 1.753, 1.626, 1.498, 1.371, 1.244, 1.116, 0.989, 0.861, 0.734, 0.607, 0.479, 0.354,
    0.238, 0.139, 0.064, 0.016
]
_LOAD_KN = [
    24.98, 26.44, 27.57, 30.13, 32.71, 36.43, 39.8, 43.8, 47.38, 51.27, 54.95, 58.74, 62.5, 66.22, 70.03, 73.71,
    77.52, 81.12, 84.56, 85.15, 82.77, 80.15, 79.85, 81.8, 83.77, 83.86, 82.28, 80.82, 80.87, 82.11, 83.18, 83.1,
    82.12, 81.3, 81.41, 82.21, 82.82, 83.95, 84.54, 84.17, 83.3, 82.81, 83.17, 83.93, 84.3, 83.78, 82.7, 81.95,
    81.85, 81.9, 81.1, 80.09, 79.69, 79.54, 79.77, 80.2, 80.58, 80.76, 80.65, 80.41, 80.24, 80.26, 80.35, 80.32,
    79.95, 78.85, 75.01, 70.92, 68.65, 63.72, 61.05, 56.71, 53.3, 49.61, 45.63, 42.35, 38.11, 34.94, 30.7, 27.42,
    23.36, 19.86, 19.59, 22.3, 24.96, 25.03, 22.82, 20.82, 20.93, 22.7, 24.16, 23.98, 22.6, 21.52, 21.7, 22.91,
    24.13, 24.54, 24.22, 23.94
]

CARD = {"position": _POSITION_M, "load": _LOAD_KN, "load_unit": "kN", "card_id": "c-1",
        "measured_at": "2026-01-15T06:30:00Z"}
CARD_WITH_TIMES = {"position": _POSITION_M, "load": _LOAD_KN, "load_unit": "kN",
                   "time": [round(i * 60 / 2.1 / 100, 4) for i in range(100)]}  # 2.1 strokes a minute

WELL_EXAMPLES = {
    "si": {"summary": "the seed's well 1#, SI units", "value": WELL},
    "field_units": {"summary": "the same well in field units (in, ft, psi)", "value": WELL_FIELD_UNITS},
}
CARD_EXAMPLES = {
    "card": {"summary": "a card with its id (idempotent re-posts) and time stamp", "value": CARD},
    "with_times": {"summary": "a card with sample times, no id", "value": CARD_WITH_TIMES},
}
DIAGNOSE_EXAMPLES = {
    "card": {"summary": "a card of no registered well", "value": {k: v for k, v in CARD.items() if k != "card_id"}},
    "described": {"summary": "the same card with its well's rod string and pump",
                  "value": {**{k: v for k, v in CARD.items() if k != "card_id"},
                            "well": {k: WELL[k] for k in ("rod_string", "pump", "fluid")}}},
}
BATCH_EXAMPLES = {"cards": {"summary": "cards of registered wells, each naming its well",
                            "value": {"cards": [{"well_id": WELL_ID, **CARD},
                                                {"well_id": WELL_ID, **CARD_WITH_TIMES}]}}}
TRAINING_EXAMPLES = {
    "defaults": {"summary": "the defaults: 64 cards per condition, calibrated on the well's cards", "value": {}},
    "chosen": {"summary": "a chosen training set", "value": {"per_condition": 32, "seed": 7, "calibrate": False}},
}
SIMULATION_EXAMPLES = {"two_conditions": {
    "summary": "4 cards each of two conditions",
    "value": {"conditions": ["normal", "gas_influence"], "cards_per_condition": 4, "severity": [0.2, 0.8],
              "seed": 1},
}}

#: A production job's result (GET /v1/jobs/{id} of a POST .../production): a normal card of a well
#: that pumps 20 h a day, its sample times giving 2.1 strokes a minute (best-fit card shortened)
PRODUCTION_RESULT = {
    "condition": "normal", "parameter": "damping", "value": 1.06, "value_range": [0.98, 1.12],
    "damping_factor": 1.06, "liquid_rate_m3_per_day": 42.97, "liquid_rate_bbl_per_day": 270.26,
    "liquid_rate_range_m3_per_day": [42.9, 43.05],
    "liquid_rate_24h_m3_per_day": 42.97, "liquid_rate_24h_bbl_per_day": 270.26,
    "daily_liquid_rate_m3_per_day": 35.81, "daily_liquid_rate_bbl_per_day": 225.22, "water_cut": 0.85,
    "daily_oil_rate_m3_per_day": 5.37, "daily_water_rate_m3_per_day": 30.44,
    "pumping_hours_per_day": 20.0, "pumping_hours_source": "well",
    "stroke_period_s": 28.571, "stroke_period_source": "time_s", "load_gain": 1.027, "load_offset_n": 1601.0,
    "fit_error": 0.0048, "converged": True, "best_fit_card": {"position_m": [0.0, 0.0012, 0.0049], "load_n": [41210.5, 41388.2, 41702.9]},
    "simulations": 30, "seconds": 0.9, "reason": None,
}
