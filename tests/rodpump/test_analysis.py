"""The downhole card computed from a surface card against the simulator's own pump card."""

from dataclasses import replace

import numpy as np
import pytest

from rodpump.analysis import card_analyses, card_analysis, downhole_card, pump_fillage, static_load_lines
from rodpump.conditions import severity_for
from rodpump.fluids import STANDARD_PRESSURE
from rodpump.solver import POLYTROPIC_EXPONENT, VAPOUR_PRESSURE, simulate_conditions
from tests.conftest import load_example

WELLS = ["seed_well_01", "seed_well_06", "rp11l_example", "fibreglass_steel"]


@pytest.mark.parametrize("name", WELLS)
# the TV leak at 0.975 of the plunger's displacement: a leak that still lets the SV open
@pytest.mark.parametrize("cid, severity", [("normal", 0.5), ("gas_influence", 0.5), ("insufficient_liquid", 0.5),
                                           ("traveling_valve_leak", severity_for("traveling_valve_leak", 0.975))])
def test_downhole_card_matches_the_simulated_pump_card(name, cid, severity):
    well = load_example(name)
    r = simulate_conditions(well, [cid], severity, points=400)
    card = downhole_card(r.position[0], r.load[0], well)
    rms = np.sqrt(np.mean((card.load - r.pump_load[0]) ** 2))
    assert rms <= 0.05 * r.fluid_load[0]
    assert card.gross_stroke == pytest.approx(r.plunger_stroke[0], rel=0.03)


@pytest.mark.parametrize("name", WELLS)
def test_fillage_of_fluid_pound_cards(name):
    """On a pumped-off well (intake at the casing pressure and a metre of liquid), a pound's pump
    card reads the liquid the chamber took in (the void's vapour, taken as a gas, is compressed
    to next to nothing: f_l + (1 - f_l) (p_v / p_d)^(1 / kappa), absolute pressures, seed Eq. 12), within 0.05. The
    well's own gas is left out (all separated) so that the pound's is the only void."""
    well = load_example(name)
    well = well.with_changes(pump_intake_pressure=well.casing_pressure + well.fluid.density * 9.80665,
                             fluid=replace(well.fluid, gas_separation_efficiency=1.0))
    severities = np.linspace(0.0, 1.0, 6)
    r = simulate_conditions(well, ["insufficient_liquid"] * 6, severities, points=400)
    gas_left = (VAPOUR_PRESSURE / (well.discharge_pressure + STANDARD_PRESSURE)) ** (1 / POLYTROPIC_EXPONENT)
    for i in range(6):
        card = downhole_card(r.position[i], r.load[i], well)
        expected = r.fillage[i] + (1 - r.fillage[i]) * gas_left
        assert pump_fillage(card.position, card.load) == pytest.approx(expected, abs=0.05)


def test_full_pump_and_analysis_record(well_1):
    r = simulate_conditions(well_1, ["normal"], 0.5, points=400)
    analysis = card_analysis(r.position[0], r.load[0], well_1)
    assert (analysis["static_load_max_n"], analysis["static_load_min_n"]) == static_load_lines(well_1)
    assert analysis["pump_fillage"] == pytest.approx(1.0, abs=0.01)
    assert analysis["gross_plunger_stroke_m"] == pytest.approx(r.plunger_stroke[0], rel=0.01)
    assert analysis["liquid_rate_estimate_m3_per_day"] == pytest.approx(r.liquid_rate[0], rel=0.03)
    assert analysis["theoretical_displacement_m3_per_day"] > analysis["liquid_rate_estimate_m3_per_day"]


def test_cards_of_many_wells_in_one_call():
    """Each card under its own well, strings of two and three tapers mixed: the same quantities,
    bit for bit, as one call per well; a taper split in two halves is the same string."""

    from rodpump.analysis import card_analyses

    two = load_example("seed_well_01")
    top, bottom = two.rods
    three = replace(two, rods=(top, replace(bottom, length=bottom.length / 2), replace(bottom, length=bottom.length / 2)))
    other = load_example("rp11l_example")
    r1 = simulate_conditions(two, ["normal", "gas_influence"], 0.5, points=200)
    r2 = simulate_conditions(other, ["insufficient_liquid"], 0.5, points=200)
    positions = np.vstack([r1.position[0], r2.position[0], r1.position[1], r1.position[0]])
    loads = np.vstack([r1.load[0], r2.load[0], r1.load[1], r1.load[0]])
    wells = [two, other, two, three]
    mixed = card_analyses(positions, loads, wells)
    for k, well in enumerate(wells[:3]):
        alone = card_analyses(positions[k:k + 1], loads[k:k + 1], well)
        assert {q: v[0] for q, v in alone.items()} == {q: v[k] for q, v in mixed.items()}
    for quantity, value in mixed.items():
        assert value[3] == pytest.approx(value[0], rel=1e-9), quantity


@pytest.mark.parametrize("cid, with_drag, without_drag", [("normal", 0.08, 0.35), ("insufficient_liquid", 0.05, 0.35),
                                                          ("gas_influence", 0.05, 0.35)])
def test_downhole_card_of_a_deviated_well(cid, with_drag, without_drag):
    """Build and hold to 36 deg (friction 0.2) simulated with rod-tubing friction: the downhole
    card with the drag taken out lies within ``with_drag`` (RMS, share of Fo) of the simulated
    pump card, the same card without the drag beyond ``without_drag`` (measured: 6.7 %, 4.1 %,
    3.6 % against 42 %, 43 %, 45 %); the strokes agree within 3 % as in a vertical well, the static
    lines within 1 %."""

    well = load_example("deviated_build_hold")
    r = simulate_conditions(well, [cid], 0.5, points=400)
    card = downhole_card(r.position[0], r.load[0], well)
    frictionless = replace(well, survey=replace(well.survey, rod_tubing_friction=0.0))
    blind = downhole_card(r.position[0], r.load[0], frictionless)

    def rms(c):
        return np.sqrt(np.mean((c.load - r.pump_load[0]) ** 2)) / r.fluid_load[0]

    assert rms(card) <= with_drag
    assert rms(blind) >= without_drag
    assert card.gross_stroke == pytest.approx(r.plunger_stroke[0], rel=0.03)
    assert static_load_lines(well) == pytest.approx((r.static_load_max[0], r.static_load_min[0]), rel=0.01)


def test_vertical_survey_leaves_the_downhole_card_unchanged():
    from rodpump.survey import Survey

    well = load_example("seed_well_06")
    vertical = well.with_changes(survey=Survey((0.0, well.rod_length), (0.0, 0.0), (0.0, 0.0)))
    r = simulate_conditions(well, ["normal", "gas_influence"], 0.5, points=200)
    today, surveyed = (card_analyses(r.position, r.load, w) for w in (well, vertical))
    assert all(np.array_equal(today[q], surveyed[q]) for q in today)
    assert np.array_equal(downhole_card(r.position, r.load, well).load, downhole_card(r.position, r.load, vertical).load)
