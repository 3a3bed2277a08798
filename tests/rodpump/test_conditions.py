"""Each condition's simulated card has the shape of physics.md section 5, asserted on measurable
features relative to the same well's normal card."""

from dataclasses import replace

import numpy as np
import pytest

from rodpump.cards import card_area, high_frequency_content, upstroke_mask
from rodpump.conditions import CONDITION_IDS, CONDITIONS, FLEET_FAULT_RANGES, fault_parameters, severity_for
from rodpump.fluids import STANDARD_PRESSURE
from rodpump.solver import POLYTROPIC_EXPONENT, POUNDING_SUBMERGENCE, VAPOUR_PRESSURE, simulate
from tests.conftest import load_example

SEVERITIES = (0.25, 0.9)
WELLS = ("seed_well_01", "seed_well_06")
# A leak's gallery cards lie where it cuts a corner and the other valve still opens (below about
# pi/2 of the plunger's displacement); its range's severe end, a fluid load only partly
# transferred, has its own test below.
LEAK_RATIOS = {"standing_valve_leak": (0.74, 1.355), "traveling_valve_leak": (0.74, 1.355)}


def gallery_severities(cid):
    return tuple(severity_for(cid, ratio) for ratio in LEAK_RATIOS[cid]) if cid in LEAK_RATIOS else SEVERITIES


@pytest.fixture(scope="module", params=WELLS)
def gallery(request):
    """All 16 conditions at two severities for one well, plus its normal card. The shapes of
    physics.md section 5 are a gas-free pump's: a well's own gas (seed_well_06 registers a
    gas-liquid ratio of 40) is all separated here, and its cards are tested in test_fluids."""
    well = load_example(request.param)
    well = well.with_changes(fluid=replace(well.fluid, gas_separation_efficiency=1.0))
    ids = [c for c in CONDITION_IDS for _ in SEVERITIES]
    severity = np.array([s for c in CONDITION_IDS for s in gallery_severities(c)])
    result = simulate(well, fault_parameters(ids, severity, np.random.default_rng(7)), points=400)
    return well, ids, result


class Card:
    """Measurable features of card i of a result."""

    def __init__(self, result, i):
        self.x = result.position[i]
        self.f = result.load[i]
        self.up = upstroke_mask(self.x)
        self.stroke = np.ptp(self.x)
        self.fo = result.fluid_load[i]
        self.f_smax = result.static_load_max[i]
        self.f_smin = result.static_load_min[i]
        self.area = card_area(self.x, self.f)
        self.rate = result.liquid_rate[i]
        self.pprl = result.polished_rod_load_max[i]
        self.mprl = result.polished_rod_load_min[i]
        self.hf = high_frequency_content(self.f)
        self.result, self.i = result, i

    def branch_load(self, up, lo, hi):
        """Mean load on the up- (True) or downstroke over the position window [lo, hi] x stroke."""
        sel = (self.up == up) & (self.x >= lo * self.stroke) & (self.x <= hi * self.stroke)
        return float(np.mean(self.f[sel]))

    def crossing(self, up, level):
        """Polished-rod position where the load first passes ``level`` (fraction of Fo above F_smin)
        on the upstroke (rising) or downstroke (falling)."""
        target = self.f_smin + level * self.fo
        x, f = self.x[self.up == up], self.f[self.up == up]
        hit = np.flatnonzero(f >= target) if up else np.flatnonzero(f <= target)
        return float(x[hit[0]]) if hit.size else np.nan


def cards(gallery, condition_id):
    well, ids, result = gallery
    index = [i for i, c in enumerate(ids) if c == condition_id]
    return [Card(result, i) for i in index], Card(result, ids.index("normal"))


def test_every_card_reached_steady_state(gallery):
    _, _, result = gallery
    assert result.converged.all()
    assert np.all(np.isfinite(result.load))


def test_normal_is_a_parallelogram_between_the_static_lines(gallery):
    (card, _), normal = cards(gallery, "normal")
    assert abs(card.branch_load(True, 0.5, 0.9) - card.f_smax) < 0.1 * card.fo
    assert abs(card.branch_load(False, 0.1, 0.5) - card.f_smin) < 0.1 * card.fo
    # area = pump work (p_d - p_s) V_out plus a little damping
    assert card.area == pytest.approx(card.fo * card.result.plunger_stroke[card.i], rel=0.15)


def test_production_is_zero_where_the_pump_cannot_deliver(gallery):
    no_flow = [c.id for c in CONDITIONS if not c.produces]
    assert set(no_flow) == {"gas_lock", "standing_valve_failure", "traveling_valve_failure", "pump_sticking",
                            "rod_parting", "tubing_leak"}
    for cid in no_flow:
        conditions, normal = cards(gallery, cid)
        for card in conditions:
            assert abs(card.rate) <= 0.01 * normal.rate, cid


@pytest.mark.parametrize("cid", ["gas_influence", "insufficient_liquid", "standing_valve_leak", "traveling_valve_leak"])
def test_production_is_reduced(gallery, cid):
    (mild, severe), normal = cards(gallery, cid)
    assert severe.rate < mild.rate < 0.97 * normal.rate


def held_and_excess_drop(card, normal):
    """How much longer than normal the downstroke holds 80 % of the fluid load, and how much longer
    than normal the fall from 80 % to 20 % takes, both as polished-rod travel [m]."""
    drop = lambda c: c.crossing(False, 0.8) - c.crossing(False, 0.2)  # noqa: E731
    return normal.crossing(False, 0.8) - card.crossing(False, 0.8), drop(card) - drop(normal)


def test_gas_influence_rounds_the_lower_right_corner(gallery):
    (mild, severe), normal = cards(gallery, "gas_influence")
    for card in (mild, severe):
        # unloading delayed and gradual (a compression curve, not a knee)
        assert card.crossing(False, 0.5) < normal.crossing(False, 0.5) - 0.05 * card.stroke
        held, excess = held_and_excess_drop(card, normal)
        assert excess > 0.03 * card.stroke and held < 2.5 * excess
        assert card.area < normal.area
    assert severe.crossing(False, 0.5) < mild.crossing(False, 0.5)


def test_a_gas_locked_chamber_follows_the_gas_law_on_absolute_pressure():
    """Both valves shut the whole stroke, the chamber's gas keeps p V^kappa (seed Eq. 12) with p
    absolute, the well's gauge pressure plus the atmosphere's: the chamber volume over the stroke
    fitted at its two ends predicts the pressure between them within 0.5 %. At an intake of 10 m
    of liquid and no casing pressure the gauge pressure would miss by a fifth."""
    well = load_example("seed_well_01")
    well = well.with_changes(casing_pressure=0.0, pump_intake_pressure=well.fluid.density * 9.80665 * 10.0,
                             fluid=replace(well.fluid, gas_separation_efficiency=1.0))
    r = simulate(well, fault_parameters(["gas_lock"], np.array([0.5])), points=400)
    area = well.pump.plunger_area
    pressure = well.discharge_pressure - r.pump_load[0] / area + STANDARD_PRESSURE  # absolute [Pa]
    z = r.pump_position[0]
    low, high = np.argmin(z), np.argmax(z)
    ratio = (pressure[low] / pressure[high]) ** (1 / POLYTROPIC_EXPONENT)
    gas_at_z0 = area * (z[high] - ratio * z[low]) / (ratio - 1)  # gas volume at z = 0 [m3]
    predicted = pressure[low] * ((gas_at_z0 + area * z[low]) / (gas_at_z0 + area * z)) ** POLYTROPIC_EXPONENT
    assert np.max(np.abs(predicted / pressure - 1)) < 0.005


def test_gas_lock_is_a_curved_bar(gallery):
    (mild, severe), normal = cards(gallery, "gas_lock")
    for card in (mild, severe):
        assert np.isnan(card.result.valve_positions["tv_open"][card.i])
        assert np.isnan(card.result.valve_positions["sv_open"][card.i])
        assert card.area < 0.35 * normal.area
        # curved: the load at mid-stroke is well off the straight line between the ends
        ends = np.interp(0.5 * card.stroke, [0, card.stroke], [card.f[0], card.f[np.argmax(card.x)]])
        assert abs(card.branch_load(True, 0.45, 0.55) - ends) > 0.05 * card.fo


def test_fluid_pound_holds_the_load_then_drops_sharply(gallery):
    """A pound is a pumped-off well's: the void its short supply leaves is vapour, which
    collapses at once when the plunger meets the liquid."""
    (mild, severe), normal = cards(gallery, "insufficient_liquid")
    for card in (mild, severe):
        # the load stays up well into the downstroke, then falls about as fast as the string's
        # stretch allows (the normal card's unloading): a knee, unlike gas's compression curve
        held, excess = held_and_excess_drop(card, normal)
        assert held > 0.15 * card.stroke and held > 3 * excess
    assert severe.crossing(False, 0.5) < mild.crossing(False, 0.5) - 0.2 * mild.stroke
    assert severe.result.fillage[severe.i] < mild.result.fillage[mild.i] < 0.95


def test_a_pound_is_at_the_pumped_off_intake(gallery):
    """A pound card's intake is the casing pressure and POUNDING_SUBMERGENCE of liquid, A_p (p_d -
    p_s) its fluid load; a well registered as pumped off pounds at its registered intake pressure,
    with its registered fluid load."""
    well, ids, result = gallery
    i = ids.index("insufficient_liquid")
    p_s = min(well.pump_intake_pressure, well.casing_pressure + well.fluid.density * 9.80665 * POUNDING_SUBMERGENCE)
    assert result.fluid_load[i] == pytest.approx(well.pump.plunger_area * (well.discharge_pressure - p_s), rel=1e-9)
    low = well.with_changes(pump_intake_pressure=well.casing_pressure + 3 * well.fluid.density * 9.80665)
    pound = simulate(low, fault_parameters(["insufficient_liquid"], np.array([0.5])))
    assert pound.fluid_load[0] == pytest.approx(low.fluid_load, rel=1e-9)
    # its supply spent, the barrel is at the vapour pressure (absolute; the well's are gauge): the
    # plunger carries p_d - p_v
    assert pound.pump_load[0].max() == pytest.approx(
        well.pump.plunger_area * (low.discharge_pressure + STANDARD_PRESSURE - VAPOUR_PRESSURE), rel=0.01)


def test_standing_valve_leak_rounds_the_lower_corners(gallery):
    (mild, severe), normal = cards(gallery, "standing_valve_leak")
    # the load reaches F_smin later in the downstroke (lower right part missing) ...
    assert severe.crossing(False, 0.2) < normal.crossing(False, 0.2) - 0.04 * normal.stroke
    # ... and the leak lowers the chamber pressure near the bottom, so the pickup starts early
    assert severe.crossing(True, 0.5) < normal.crossing(True, 0.5) - 0.02 * normal.stroke
    assert severe.crossing(False, 0.2) < mild.crossing(False, 0.2)


def test_travelling_valve_leak_rounds_the_upper_corners(gallery):
    (mild, severe), normal = cards(gallery, "traveling_valve_leak")
    # the pickup is delayed (upper left part missing) and the unloading starts early
    assert severe.crossing(True, 0.5) > normal.crossing(True, 0.5) + 0.015 * normal.stroke
    assert severe.crossing(False, 0.5) > normal.crossing(False, 0.5) + 0.03 * normal.stroke
    assert severe.crossing(True, 0.5) > mild.crossing(True, 0.5)


@pytest.mark.parametrize("well_name", WELLS)
def test_a_leak_beyond_the_plunger_displacement_transfers_part_of_the_fluid_load(well_name):
    """At its range's severe end a leak outruns the plunger: the other valve no longer opens and
    the pump delivers nothing, yet the chamber's pressure follows the plunger's speed, so the
    rods carry part of the fluid load on the stroke where a sound pump carries none (SV) or all
    (TV) of it: a card between a normal one and the failure's flat bar. (A gas-free pump, as the
    gallery's: free gas in the chamber takes up the pressure's swing.)"""
    well = load_example(well_name)
    well = well.with_changes(fluid=replace(well.fluid, gas_separation_efficiency=1.0))
    ids = ["normal", "standing_valve_leak", "standing_valve_failure", "traveling_valve_leak",
           "traveling_valve_failure"]
    result = simulate(well, fault_parameters(ids, np.array([0.0, 1.0, 0.0, 1.0, 0.0])), points=400)
    normal, sv_leak, sv_failure, tv_leak, tv_failure = (Card(result, i) for i in range(len(ids)))
    for card in (sv_leak, tv_leak):
        assert abs(card.rate) < 0.02 * normal.rate
    carried = lambda c, up: (c.branch_load(up, 0.3, 0.7) - c.f_smin) / c.fo  # noqa: E731
    assert carried(normal, False) + 0.25 < carried(sv_leak, False) < carried(sv_failure, False) - 0.15
    assert carried(tv_failure, True) + 0.15 < carried(tv_leak, True) < carried(normal, True) - 0.25


@pytest.mark.parametrize("cid, line", [("standing_valve_failure", "f_smax"), ("traveling_valve_failure", "f_smin")])
def test_valve_failure_is_a_flat_bar_on_a_static_line(gallery, cid, line):
    conditions, normal = cards(gallery, cid)
    for card in conditions:
        assert abs(np.mean(card.f) - getattr(card, line)) < 0.12 * card.fo
        assert np.ptp(card.f) < 0.35 * card.fo
        assert abs(card.area) < 0.15 * normal.area


def test_top_pump_bump_spikes_near_the_top(gallery):
    (mild, severe), normal = cards(gallery, "top_pump_bump")
    near_top = lambda c: np.max(c.f[c.x > 0.9 * c.stroke])  # noqa: E731
    assert near_top(severe) > near_top(normal) + 0.05 * normal.fo
    assert near_top(severe) > near_top(mild)


def test_bottom_pump_bump_drops_the_load_near_the_bottom(gallery):
    (mild, severe), normal = cards(gallery, "bottom_pump_bump")
    near_bottom = lambda c: np.min(c.f[c.x < 0.1 * c.stroke])  # noqa: E731
    assert near_bottom(severe) < near_bottom(normal) - 0.05 * normal.fo
    assert near_bottom(severe) < near_bottom(mild)


def test_pump_sticking_is_an_oblique_bar_with_the_string_stiffness(gallery):
    well, _, _ = gallery
    conditions, normal = cards(gallery, "pump_sticking")
    for card in conditions:
        slope, intercept = np.polyfit(card.x, card.f, 1)
        residual = card.f - (slope * card.x + intercept)
        assert slope == pytest.approx(1 / well.rod_compliance, rel=0.15)
        assert np.std(residual) < 0.05 * np.ptp(card.f)
        assert abs(card.area) < 0.15 * normal.area


def test_rod_parting_is_a_flat_bar_below_the_minimum_static_load(gallery):
    conditions, normal = cards(gallery, "rod_parting")
    for card in conditions:
        assert card.pprl < 0.95 * card.f_smin
        assert abs(card.area) < 0.1 * normal.area
    mild, severe = conditions
    assert np.mean(severe.f) < np.mean(mild.f)  # a shallower break leaves less string


def test_tubing_leak_lowers_the_upper_load_line(gallery):
    (mild, severe), normal = cards(gallery, "tubing_leak")
    for card in (mild, severe):
        assert card.branch_load(True, 0.5, 0.9) < normal.branch_load(True, 0.5, 0.9) - 0.1 * card.fo
        assert abs(card.branch_load(False, 0.1, 0.5) - normal.branch_load(False, 0.1, 0.5)) < 0.1 * card.fo
    assert severe.branch_load(True, 0.5, 0.9) < mild.branch_load(True, 0.5, 0.9)


def test_plunger_out_of_barrel_cuts_the_upper_right_corner(gallery):
    (mild, severe), normal = cards(gallery, "plunger_out_of_barrel")
    top_load = lambda c: c.branch_load(True, 0.88, 0.97)  # noqa: E731
    assert top_load(severe) < top_load(normal) - 0.3 * normal.fo
    assert top_load(severe) < top_load(mild)
    assert severe.branch_load(True, 0.4, 0.6) == pytest.approx(normal.branch_load(True, 0.4, 0.6), abs=0.1 * normal.fo)


def test_heavy_oil_makes_a_fat_rounded_card(gallery):
    (mild, severe), normal = cards(gallery, "heavy_oil")
    assert severe.pprl > normal.pprl + 0.1 * normal.fo
    assert severe.mprl < normal.mprl - 0.1 * normal.fo
    assert severe.area > normal.area
    assert severe.pprl > mild.pprl


def test_sand_production_makes_burrs(gallery):
    (mild, severe), normal = cards(gallery, "sand_production")
    assert severe.hf > 3 * normal.hf
    assert mild.hf > 1.5 * normal.hf


def test_severity_for_inverts_the_range():
    for cid in ("standing_valve_leak", "heavy_oil", "rod_parting"):
        (mild, severe), = next(c for c in CONDITIONS if c.id == cid).ranges.values()
        value = mild + 0.3 * (severe - mild)
        severity = severity_for(cid, value)
        assert severity == pytest.approx(0.3)
        (name,) = next(c for c in CONDITIONS if c.id == cid).ranges
        assert getattr(fault_parameters([cid], severity), name)[0] == pytest.approx(value)
    with pytest.raises(ValueError, match="outside"):
        severity_for("standing_valve_leak", 10.0)
    with pytest.raises(ValueError, match="fault parameters"):
        severity_for("tubing_leak", 0.5)


def test_ranges_replace_a_conditions_range_of_the_parameters_they_name():
    ids = ["standing_valve_leak", "tubing_leak", "normal"]
    table = fault_parameters(ids, 0.5)
    fleet = fault_parameters(ids, 0.5, ranges={"standing_valve_leak": {"sv_leak": (4.0, 12.0)},
                                               "tubing_leak": {"tubing_leak_share": (0.1, 0.3)}})
    assert table.sv_leak[0] == pytest.approx(2.25) and fleet.sv_leak[0] == pytest.approx(8.0)
    # the parameter a range leaves out keeps its condition's; other conditions are untouched
    assert fleet.tubing_leak_share[1] == pytest.approx(0.2)
    assert fleet.tubing_leak_depth[1] == pytest.approx(table.tubing_leak_depth[1])
    assert fleet.sv_leak[2] == table.sv_leak[2] == 0.0
    with pytest.raises(ValueError, match="'normal' sets no fault parameter, not sv_leak"):
        fault_parameters(ids, 0.5, ranges={"normal": {"sv_leak": (1.0, 2.0)}})


def test_the_fleets_ranges_name_only_what_their_conditions_set():
    for cid, ranges in FLEET_FAULT_RANGES.items():
        table = next(c for c in CONDITIONS if c.id == cid).ranges
        assert set(ranges) <= set(table)
        for name, (mild, severe) in ranges.items():
            values = getattr(fault_parameters([cid] * 2, np.array([0.0, 1.0]), ranges=FLEET_FAULT_RANGES), name)
            assert values == pytest.approx([mild, severe])


def test_a_pump_that_leaks_back_more_than_it_lifts_produces_nothing():
    """Severe leaks with the plunger's slip pass more back than the pump lifts: the column drains
    into the well and the surface gets nothing, not a negative rate."""
    well = load_example("seed_well_06")
    ids = ["standing_valve_leak", "traveling_valve_leak"] * 2
    result = simulate(well, fault_parameters(ids, np.array([1.0, 1.0, 0.8, 0.8])), points=200)
    assert np.all(result.liquid_rate >= 0.0) and np.all(result.volume_per_stroke >= 0.0)
    assert np.all(result.liquid_rate < 0.02 * simulate(well, fault_parameters(["normal"], 0.0)).liquid_rate[0])
